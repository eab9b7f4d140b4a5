"""The on-disk store of computed results (gyrover._store): exact, keyed, self-healing, and
what keeps a fresh process from redoing the LQR design's symbolic model."""

from __future__ import annotations

import numpy as np
import pytest
from fresh_process import run_fresh

from gyrover import _store


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("GYROVER_CACHE_DIR", str(tmp_path))
    return tmp_path


def _counting(values):
    calls = []

    def compute():
        calls.append(1)
        return tuple(np.array(v) for v in values)

    return compute, calls


def test_a_result_is_computed_once_and_read_back_exactly(cache):
    x = np.array([0.1, -1 / 3, 5e-324, np.pi])  # a subnormal too: bits, not text
    compute, calls = _counting([x, [[1.0, 2.0]]])
    a = _store.stored_arrays("t", "k1", compute)
    b = _store.stored_arrays("t", "k1", compute)
    assert len(calls) == 1
    for u, v in zip(a, b, strict=True):
        assert u.dtype == v.dtype and u.shape == v.shape
        np.testing.assert_array_equal(u, v)
    assert b[0].tobytes() == x.tobytes()
    # another key, or another kind: computed
    _store.stored_arrays("t", "k2", compute)
    _store.stored_arrays("u", "k1", compute)
    assert len(calls) == 3
    # under the directory named by the sources' hash
    assert list(cache.glob(f"{_store.package_hash()[:16]}/t/*.npz"))


def test_a_damaged_entry_is_computed_again(cache):
    compute, calls = _counting([[1.0, 2.0]])
    _store.stored_arrays("t", "k", compute)
    (entry,) = cache.glob("*/t/*.npz")
    entry.write_bytes(b"not a zip file")
    np.testing.assert_array_equal(_store.stored_arrays("t", "k", compute)[0], [1.0, 2.0])
    assert len(calls) == 2
    _store.stored_arrays("t", "k", compute)  # and rewritten
    assert len(calls) == 2


def test_a_cache_that_cannot_be_written_is_skipped(tmp_path, monkeypatch):
    # the cache "directory" is a file: no one, root included, can create folders in it
    blocked = tmp_path / "a-file"
    blocked.write_text("")
    monkeypatch.setenv("GYROVER_CACHE_DIR", str(blocked))
    compute, calls = _counting([[3.0]])
    assert _store.stored_arrays("t", "k", compute)[0][0] == 3.0
    assert _store.stored_arrays("t", "k", compute)[0][0] == 3.0
    assert len(calls) == 2
    assert blocked.read_text() == ""


_LQR_PROBE = (
    "from gyrover.control.lqr import lqr_gain_vector; import gyrover.derivation as d; "
    "v = lqr_gain_vector(); print(' '.join(x.hex() for x in v.tolist())); "
    "print(d.derive.cache_info().currsize)"
)


def test_a_fresh_process_reads_the_lqr_design_without_the_symbolic_model(tmp_path):
    cold = run_fresh(_LQR_PROBE, tmp_path).split("\n")
    warm = run_fresh(_LQR_PROBE, tmp_path).split("\n")
    assert cold[1] == "1"  # designed: the sympy derivation of eqs. (1)-(2) ran
    assert warm[1] == "0"  # read back: it did not
    assert warm[0] == cold[0]  # the same gains, bit for bit
