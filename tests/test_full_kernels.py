"""Generated kernels of the full robot against the symbolic derivation (Kane)."""

import numpy as np
import pytest
import sympy as sp

from gyrover.full import codegen
from gyrover.full.derivation import derive
from gyrover.full.model import accelerations, contact_force, energy, momentum
from gyrover.full.params import FullParams


@pytest.fixture(scope="module")
def sym():
    d = derive()
    args = (*d.params, *d.q, *d.u, *d.tau)
    return d, {
        "M": sp.lambdify(args, d.mass_matrix, "numpy"),
        "F": sp.lambdify(args, d.forcing, "numpy"),
        "cA": sp.lambdify(args, d.contact_A, "numpy"),
        "cb": sp.lambdify(args, d.contact_b, "numpy"),
        "E": sp.lambdify(args, d.energy, "numpy"),
        "h": sp.lambdify(args, d.h, "numpy"),
    }


def _random_cases(n, seed=1):
    rng = np.random.default_rng(seed)
    base = FullParams(c_yaw=0.3).vector()
    for _ in range(n):
        p = base * rng.uniform(0.5, 1.5, base.size)
        q = rng.uniform(-np.pi, np.pi, 6)
        q[1] = rng.uniform(0.3, np.pi - 0.3)
        u = rng.normal(0, 3, 6)
        u[5] = rng.normal(0, 300)
        tau = rng.normal(0, 1, 3)
        yield p, q, u, tau


def test_generated_kernels_match_symbolic_form(sym):
    _, f = sym
    for p, q, u, tau in _random_cases(40):
        a = (*p, *q, *u, *tau)
        M = np.array(f["M"](*a), float)
        F = np.array(f["F"](*a), float).ravel()
        ref = np.linalg.solve(M, F)
        got = accelerations(p, q, u, tau)
        assert np.allclose(got, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
        cf = np.array(f["cA"](*a), float) @ ref + np.array(f["cb"](*a), float).ravel()
        got_c = contact_force(p, q, u, tau)
        assert np.allclose(got_c, cf, rtol=1e-12, atol=1e-12 * np.abs(cf).max())
        assert energy(p, q, u) == pytest.approx(float(f["E"](*a)), rel=1e-12)
        assert momentum(p, q, u) == pytest.approx(float(f["h"](*a)), rel=1e-12)


def test_batch_leading_dimension(sym):
    cases = list(_random_cases(5, seed=2))
    P, Q, U, T = (np.array(x) for x in zip(*cases, strict=True))
    got = accelerations(P, Q, U, T)
    assert got.shape == (5, 6)
    for k in range(5):
        assert np.array_equal(got[k], accelerations(P[k], Q[k], U[k], T[k]))


def test_generated_file_is_current():
    assert codegen.KERNELS_PATH.read_text() == codegen.generate()


def test_mass_matrix_symmetric_positive(sym):
    _, f = sym
    for p, q, u, tau in _random_cases(10, seed=3):
        M = np.array(f["M"](*p, *q, *u, *tau), float)
        assert np.allclose(M, M.T, rtol=1e-14, atol=1e-14)
        assert np.linalg.eigvalsh(M).min() > 0
