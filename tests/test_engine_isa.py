"""The vector-width setting of the compiled engines (gyrover.engine.isa)."""

from __future__ import annotations

import numba
import pytest

from gyrover.engine import isa


def test_setting_is_validated(monkeypatch):
    monkeypatch.setenv("GYROVER_VECTOR_WIDTH", "1024")
    with pytest.raises(ValueError, match="256 or 512"):
        isa.vector_width_setting()
    monkeypatch.setenv("GYROVER_VECTOR_WIDTH", "256")
    assert isa.vector_width_setting() == "256"
    monkeypatch.delenv("GYROVER_VECTOR_WIDTH")
    assert isa.vector_width_setting() == "512"


def test_configure_leaves_numba_alone_when_asked(monkeypatch):
    monkeypatch.setattr(numba.config, "CPU_FEATURES", None)
    monkeypatch.setenv("GYROVER_VECTOR_WIDTH", "256")
    assert isa.configure() is None and numba.config.CPU_FEATURES is None
    monkeypatch.setenv("GYROVER_VECTOR_WIDTH", "512")
    monkeypatch.setenv("NUMBA_CPU_FEATURES", "+avx2")  # the user's own choice wins
    assert isa.configure() is None and numba.config.CPU_FEATURES is None


def test_configure_on_this_cpu(monkeypatch):
    import llvmlite.binding as llvm

    monkeypatch.setattr(numba.config, "CPU_FEATURES", None)
    monkeypatch.delenv("NUMBA_CPU_FEATURES", raising=False)
    monkeypatch.setenv("GYROVER_VECTOR_WIDTH", "512")
    host = llvm.get_host_cpu_features().flatten()
    got = isa.configure()
    if "+avx512f" in host.split(","):
        assert got == host + ",-prefer-256-bit" == numba.config.CPU_FEATURES
    else:
        assert got is None
