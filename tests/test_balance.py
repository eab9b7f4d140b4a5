"""Balance control, Sec. 4 (Proposition 1) and Sec. 7.1: eq. (7), the Lyapunov argument,
the closed-form lean error, and the closed loop on the torque plant."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from gyrover import model
from gyrover.control.balance import (
    PAPER,
    BalanceGains,
    balance_accelerations,
    closed_form_lean_error,
    in_domain_D,
    lean_jerk_coefficients,
    lyapunov_v,
    sigma,
    steady_turn_gamma_dot,
)
from gyrover.params import Params
from gyrover.sim import simulate, simulate_batch

H = math.pi / 2
THIN = Params()
GEN = Params(m=5.0, R=0.2, Ix=0.06, Iz=0.078, g=9.81)  # I_z = 1.3 I_x
finite = dict(allow_nan=False, allow_infinity=False)

# ----------------------------------------------------------- symbols used throughout
t = sp.symbols("t", real=True)
e0, e1, e2 = sp.symbols("e e_d e_dd", real=True)  # e = beta - pi/2, e', e''
k1s = sp.symbols("k_1", positive=True)


def _ddt(expr, e3):
    """d/dt of expr(e, e', e'') along a trajectory with e''' = e3."""
    return sp.diff(expr, e0) * e1 + sp.diff(expr, e1) * e2 + sp.diff(expr, e2) * e3


E3_PROP1 = -(3 * e0 + 5 * e1 + 3 * e2)  # eq. (11)
E3_K1 = -((2 + k1s) * e0 + (3 + 2 * k1s) * e1 + (2 + k1s) * e2)  # Sec. 7.1
V_EQ10 = e0**2 / 2 + (e1 + e0) ** 2 / 2 + (e2 + 2 * (e1 + e0)) ** 2 / 2  # eq. (10), read right
V_STAR = e0**2 / 2 + (e1 + e0) ** 2 / 2 + (e2 + (1 + k1s) * (e1 + e0)) ** 2 / 2  # Sec. 7.1


# ============================================================ eq. (7): h1, h2, h3
@pytest.fixture(scope="module")
def jerk_sympy():
    """d/dt of beta_ddot of eq. (6) (general G_m, I_m, J_m), differentiated by sympy with
    alpha_ddot = u5, gamma_ddot = u6, lambdified."""
    b, a_, g_ = (sp.Function(n)(t) for n in ("beta", "alpha", "gamma"))
    Gm, Im, Jm, u5, u6 = sp.symbols("G_m I_m J_m u5 u6")
    bdd = (-Gm * sp.cos(b) - Im * sp.cos(b) * sp.sin(b) * a_.diff(t) ** 2
           - Jm * sp.sin(b) * a_.diff(t) * g_.diff(t))
    B, BD, AD, GD = sp.symbols("B BD AD GD")
    jerk = bdd.diff(t).subs({a_.diff(t, 2): u5, g_.diff(t, 2): u6}).subs(
        {b.diff(t): BD, a_.diff(t): AD, g_.diff(t): GD}).subs(b, B)
    return sp.lambdify((Gm, Im, Jm, B, AD, BD, GD, u5, u6), jerk, "numpy")


def _paper_h(p, beta, ad, gd):
    """h1, h2, h3 of eq. (7) exactly as printed."""
    h1 = p.Gm * np.sin(beta) - p.Im * np.cos(2 * beta) * ad**2
    h2 = -p.Im * np.sin(2 * beta) * ad - p.Jm * np.sin(beta) * gd
    h3 = -p.Jm * np.sin(beta) * ad**2
    return h1, h2, h3


@pytest.mark.parametrize("p", [THIN, GEN], ids=["thin", "general"])
def test_h_coefficients_are_the_lean_jerk(jerk_sympy, p):
    """beta''' = h1 beta_dot + h2 u5 + h3 u6 (corrected h's) equals the time derivative of
    eq. (6) by sympy and by finite differences; the printed h1 and h3 do not."""
    rng = np.random.default_rng(17)
    n = 1000
    b = rng.uniform(0.2, np.pi - 0.2, n)
    ad, bd, gd = rng.uniform(-10, 10, (3, n))
    u5, u6 = rng.uniform(-20, 20, (2, n))
    exact = jerk_sympy(p.Gm, p.Im, p.Jm, b, ad, bd, gd, u5, u6)
    h1, h2, h3 = lean_jerk_coefficients(p, b, ad, gd)
    ours = h1 * bd + h2 * u5 + h3 * u6
    scale = np.abs(h1 * bd) + np.abs(h2 * u5) + np.abs(h3 * u6) + 1.0
    assert np.all(np.abs(ours - exact) <= 1e-12 * scale)
    # finite differences of lean_acceleration along (bd, u5, u6)
    h = 1e-5

    def L(k):
        return model.lean_acceleration(p, b + k * h * bd, ad + k * h * u5, gd + k * h * u6)

    fd = (-L(2) + 8 * L(1) - 8 * L(-1) + L(-2)) / (12 * h)
    assert np.all(np.abs(fd - exact) <= 1e-6 * scale)
    # the print: h1 lacks -J_m cos(b) ad gd, h3 has ad^2 for ad
    ph1, ph2, ph3 = _paper_h(p, b, ad, gd)
    np.testing.assert_allclose(ph2, h2, rtol=1e-13, atol=1e-13)  # h2 is right
    np.testing.assert_allclose(ph1 - h1, p.Jm * np.cos(b) * ad * gd, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(h3 / ph3, 1 / ad, rtol=1e-12)
    printed = ph1 * bd + ph2 * u5 + ph3 * u6
    assert np.mean(np.abs(printed - exact) > 1e-6 * scale) > 0.99
    # printed h1 with corrected h3, and corrected h1 with printed h3, each fail too
    assert np.mean(np.abs(ph1 * bd + h2 * u5 + h3 * u6 - exact) > 1e-6 * scale) > 0.95
    assert np.mean(np.abs(h1 * bd + h2 * u5 + ph3 * u6 - exact) > 1e-6 * scale) > 0.95


@pytest.mark.parametrize("k1", [1.0, 0.5, 3.0])
@pytest.mark.parametrize("p", [THIN, GEN], ids=["thin", "general"])
def test_closed_loop_jerk_is_linear(p, k1):
    """With (u5, u6) of the law, d/dt beta_ddot (finite differences of lean_acceleration along
    the closed-loop field) equals -((2+k1) e + (3+2k1) e' + (2+k1) e'') (eq. 11 for k1 = 1)."""
    rng = np.random.default_rng(int(10 * k1))
    n = 500
    s = np.zeros((n, 8))
    s[:, 3] = rng.uniform(0.4, np.pi - 0.4, n)
    s[:, 5] = rng.uniform(0.3, 5, n) * rng.choice([-1, 1], n)
    s[:, 6] = rng.uniform(-2, 2, n)
    s[:, 7] = rng.uniform(-10, 10, n)
    u5, u6 = balance_accelerations(p, s, BalanceGains(k1=k1))
    b, ad, bd, gd = s[:, 3], s[:, 5], s[:, 6], s[:, 7]
    h = 1e-5

    def L(k):
        return model.lean_acceleration(p, b + k * h * bd, ad + k * h * u5, gd + k * h * u6)

    jerk = (-L(2) + 8 * L(1) - 8 * L(-1) + L(-2)) / (12 * h)
    e, edd = b - H, model.lean_acceleration(p, b, ad, gd)
    target = -((2 + k1) * e + (3 + 2 * k1) * bd + (2 + k1) * edd)
    scale = np.abs(u6) + np.abs(u5) + np.abs(target) + 1.0
    assert np.all(np.abs(jerk - target) <= 1e-7 * scale)


# ========================================================= Lyapunov functions (sympy)
def test_lyapunov_eq10_decays_as_minus_2V():
    """V of eq. (10), read as e^2/2 + (e'+e)^2/2 + (e''+2(e'+e))^2/2, satisfies V' = -2V
    along e''' = -(3e + 5e' + 3e'') (eqs. 11-13)."""
    dV = _ddt(V_EQ10, E3_PROP1)
    assert sp.expand(dV + 2 * V_EQ10) == 0
    true_12 = -e0**2 - (e1 + e0) ** 2 - (e2 + 2 * (e1 + e0)) ** 2
    assert sp.expand(dV - true_12) == 0
    # the print of eq. (12) lacks the square on the last term
    printed_12 = -e0**2 - (e1 + e0) ** 2 - (e2 + 2 * (e1 + e0))
    assert sp.expand(dV - printed_12) != 0
    # and lyapunov_v is this V
    rng = np.random.default_rng(0)
    x = rng.normal(size=(3, 50))
    f = sp.lambdify((e0, e1, e2), V_EQ10)
    np.testing.assert_allclose(lyapunov_v(*x), f(*x), rtol=1e-14)


def test_eq10_as_printed_is_not_a_lyapunov_function():
    """Eq. (10) literally: e^2/2 + (e'+e)^2/2 [no operator] e'' + 2(e'+e)^2/2 -- read with a
    '+' it is not positive definite and does not satisfy V' = -2V."""
    V_lit = e0**2 / 2 + (e1 + e0) ** 2 / 2 + e2 + 2 * (e1 + e0) ** 2 / 2
    assert V_lit.subs({e0: 0, e1: 0, e2: -1}) == -1
    assert sp.expand(_ddt(V_lit, E3_PROP1) + 2 * V_lit) != 0


def test_printed_steps_between_eq11_and_eq12():
    """The first line of V' after eq. (11) prints (beta - pi/2) for e e'; the next line prints
    3(e'' + 2(e'+e))(e'' + e' + e) for the last term, which is really
    -(e'' + 2(e'+e))(e'' + 3e' + 3e)."""
    z3 = e2 + 2 * (e1 + e0)
    dV = _ddt(V_EQ10, E3_PROP1)
    printed_line1 = e0 + (e1 + e0) * (e2 + e1) + z3 * (E3_PROP1 + 2 * (e2 + e1))
    corrected_line1 = e0 * e1 + (e1 + e0) * (e2 + e1) + z3 * (E3_PROP1 + 2 * (e2 + e1))
    assert sp.expand(corrected_line1 - dV) == 0
    assert sp.expand(printed_line1 - dV) != 0
    last_true = sp.expand(z3 * (E3_PROP1 + 2 * (e2 + e1)))
    assert sp.expand(last_true + z3 * (e2 + 3 * e1 + 3 * e0)) == 0
    assert sp.expand(last_true - 3 * z3 * (e2 + e1 + e0)) != 0


def test_sec71_vstar_derivative():
    """Sec. 7.1: along e''' = -((2+k1)e + (3+2k1)e' + (2+k1)e''), the paper's claim
    V*' = -e^2 - k1 (e'+e)^2 - (e'' + (1+k1)(e'+e))^2 holds exactly (for every k1);
    V*' = -2 V* only for k1 = 1."""
    dV = _ddt(V_STAR, E3_K1)
    claim = -e0**2 - k1s * (e1 + e0) ** 2 - (e2 + (1 + k1s) * (e1 + e0)) ** 2
    assert sp.expand(dV - claim) == 0
    assert sp.expand((dV + 2 * V_STAR).subs(k1s, 1)) == 0
    assert sp.expand((dV + 2 * V_STAR).subs(k1s, 2)) != 0
    # V*' <= -2 min(1, k1) V*: the decay rate of V* is min(1, k1), not 1
    assert sp.expand(dV + 2 * V_STAR - (1 - k1s) * (e1 + e0) ** 2) == 0
    # lyapunov_v(k1) is V*
    rng = np.random.default_rng(1)
    x = rng.normal(size=(3, 50))
    f = sp.lambdify((e0, e1, e2), V_STAR.subs(k1s, 2.5))
    np.testing.assert_allclose(lyapunov_v(*x, k1=2.5), f(*x), rtol=1e-14)


def test_eq14_and_alpha_dot_solution():
    """Eq. (14): V_alpha = sqrt(k2 V)/4 + ad^2/2 has V_alpha' = -((k2 V)^(1/4)/2 - s0 ad)^2
    under eq. (8) with V' = -2V. The solution after it is alpha_dot (printed: alpha_ddot):
    ad(t) = e^-t ad(0) + 2 (e^-t/2 - e^-t) V0^(1/4) (k2 = 1)."""
    V, ad, k2 = sp.symbols("V alpha_dot k_2", positive=True)
    for s0 in (1, -1):
        u5 = -(ad - s0 * (k2 * V) ** sp.Rational(1, 4))
        Va = sp.sqrt(k2 * V) / 4 + ad**2 / 2
        dVa = sp.diff(Va, V) * (-2 * V) + sp.diff(Va, ad) * u5
        assert sp.simplify(dVa + ((k2 * V) ** sp.Rational(1, 4) / 2 - s0 * ad) ** 2) == 0
    V0, a0 = sp.symbols("V_0 a_0", positive=True)
    sol = sp.exp(-t) * a0 + 2 * (sp.exp(-t / 2) - sp.exp(-t)) * V0 ** sp.Rational(1, 4)
    rhs = -(sol - sp.exp(-t / 2) * V0 ** sp.Rational(1, 4))  # eq. (8) with V = e^-2t V0
    assert sp.simplify(sp.diff(sol, t) - rhs) == 0 and sol.subs(t, 0) == a0
    # read as printed (alpha_ddot = sol) it contradicts eq. (8) at t = 0: ad(0) != ad'(0)
    assert sp.simplify(sol.subs(t, 0) - rhs.subs(t, 0)) != 0


# ====================================================== closed-form lean error
def test_closed_form_symbolic_and_printed_parenthesis():
    """The Sec. 4 solution with /2 over the whole bracket solves eq. (11) with e(0) = a,
    e'(0) = b, e''(0) = c; as printed (/2 on the cosine term only) it misses e(0) = a."""
    a, b, c = sp.symbols("a b c", real=True)
    r2 = sp.sqrt(2)
    br = (3 * a + 2 * b + c) + r2 * (a + b) * sp.sin(r2 * t) - (a + 2 * b + c) * sp.cos(r2 * t)
    e = sp.exp(-t) * br / 2
    ode = e.diff(t, 3) + 3 * e.diff(t, 2) + 5 * e.diff(t) + 3 * e
    assert sp.simplify(ode) == 0
    assert [sp.simplify(e.diff(t, k).subs(t, 0)) for k in range(3)] == [a, b, c]
    printed = sp.exp(-t) * ((3 * a + 2 * b + c) + r2 * (a + b) * sp.sin(r2 * t)
                            - (a + 2 * b + c) * sp.cos(r2 * t) / 2)
    assert sp.simplify(printed.subs(t, 0) - a) != 0
    # the numeric closed_form_lean_error is this formula
    f = sp.lambdify((t, a, b, c), e)
    tt = np.linspace(0, 10, 101)
    np.testing.assert_allclose(closed_form_lean_error(tt, 0.1, -0.2, 0.3),
                               f(tt, 0.1, -0.2, 0.3), rtol=1e-13, atol=1e-16)


@pytest.mark.parametrize("k1", [1.0, 0.3, 0.5, 2.0, 3.0, 7.0])
@pytest.mark.parametrize("abc", [(0.1, 0.0, 0.0), (-0.2, 0.3, -0.1), (0.05, -0.4, 1.2)])
def test_closed_form_solves_ode_and_initial_conditions(k1, abc):
    """closed_form_lean_error equals a tight numerical solution of
    e''' = -((2+k1) e + (3+2k1) e' + (2+k1) e'') and meets e(0)=a, e'(0)=b, e''(0)=c."""
    a, b, c = abc
    tt = np.linspace(0.0, 15.0, 301)

    def rhs(_, y):
        return [y[1], y[2], -((2 + k1) * y[0] + (3 + 2 * k1) * y[1] + (2 + k1) * y[2])]

    sol = solve_ivp(rhs, (0, 15), [a, b, c], method="DOP853", rtol=1e-13, atol=1e-15, t_eval=tt)
    cf = closed_form_lean_error(tt, a, b, c, k1=k1)
    assert cf.shape == tt.shape
    np.testing.assert_allclose(cf, sol.y[0], rtol=0, atol=1e-11)
    h = 1e-3
    ts = h * np.arange(-3, 4)
    v = closed_form_lean_error(ts, a, b, c, k1=k1)
    d1 = (-v[0] + 9 * v[1] - 45 * v[2] + 45 * v[4] - 9 * v[5] + v[6]) / (60 * h)
    d2 = (2 * v[0] - 27 * v[1] + 270 * v[2] - 490 * v[3] + 270 * v[4] - 27 * v[5] + 2 * v[6]) / (
        180 * h * h)
    assert v[3] == pytest.approx(a, abs=1e-14)
    assert d1 == pytest.approx(b, abs=1e-9)
    assert d2 == pytest.approx(c, abs=1e-6)


@settings(max_examples=300, deadline=None, derandomize=True, database=None)
@given(a=st.floats(-1, 1, **finite), b=st.floats(-2, 2, **finite), c=st.floats(-5, 5, **finite))
def test_sigma_bounds_the_lean_error(a, b, c):
    """|e(t)| <= e^-t sigma for all t (so sigma < pi/2 keeps 0 < beta < pi)."""
    tt = np.linspace(0, 10, 2001)
    e = closed_form_lean_error(tt, a, b, c)
    assert np.all(np.abs(e) <= np.exp(-tt) * sigma(a, b, c) + 1e-12)


def test_sigma_hand_computed():
    # a = 0.1, b = c = 0: 0.3/2 + 0.1/2 + 0.1/sqrt2
    assert sigma(0.1, 0.0, 0.0) == pytest.approx(0.2 + 0.1 / math.sqrt(2), rel=1e-15)
    # a = 0.1, b = 0.2, c = -0.3: |0.4|/2 + |0.2|/2 + |0.3|/sqrt2
    assert sigma(0.1, 0.2, -0.3) == pytest.approx(0.3 + 0.3 / math.sqrt(2), rel=1e-14)
    # signs matter through the absolute values: a = -1, b = 1, c = 0 -> 1/2 + 1/2 + 0
    assert sigma(-1.0, 1.0, 0.0) == pytest.approx(1.0, rel=1e-15)
    assert sigma(0.0, 0.0, 0.0) == 0.0


def test_in_domain_D_hand_computed():
    p = THIN
    # upright, steady: c = beta_ddot(0) = -Gm cos(pi/2) ... = ~0; a = 0, b = 0.2
    sg, inside = in_domain_D(p, H, 0.5, 0.2, 0.0)
    assert sg == pytest.approx(0.4 / 2 + 0.4 / 2 + 0.2 / math.sqrt(2), rel=1e-12)
    assert inside
    # beta0 = pi/2 + 0.1 with the steady-turn gamma_dot: c = 0, sigma = 0.2 + 0.1/sqrt2
    gd = steady_turn_gamma_dot(p, H + 0.1, 0.5)
    sg, inside = in_domain_D(p, H + 0.1, 0.5, 0.0, gd)
    assert sg == pytest.approx(0.2 + 0.1 / math.sqrt(2), abs=1e-12) and inside
    # with gamma_dot = 0: c = -Gm cos b - Im cos b sin b ad^2 (cos b = -sin 0.1)
    c = p.Gm * math.sin(0.1) + p.Im * math.sin(0.1) * math.cos(0.1) * 0.25
    sg, inside = in_domain_D(p, H + 0.1, 0.5, 0.0, 0.0)
    assert sg == pytest.approx(sigma(0.1, 0.0, c), rel=1e-12)
    assert sg > H and not inside  # gravity alone (c ~ 4.6) puts this start outside D
    # alpha_dot(0) = 0 is excluded from D, and so are leans outside (0, pi)
    assert not in_domain_D(p, H, 0.0, 0.0, 0.0)[1]
    assert not in_domain_D(p, -0.1, 0.5, 0.0, 0.0)[1]
    assert not in_domain_D(p, math.pi + 0.1, 0.5, 0.0, 0.0)[1]
    # the boundary sigma = pi/2: upright, b = 0, so sigma = |c| = J_m |gamma_dot| (ad = 1)
    for eps, expected in ((-1e-6, True), (1e-6, False)):
        sg, inside = in_domain_D(p, H, 1.0, 0.0, -(H + eps) / p.Jm)
        assert sg == pytest.approx(H + eps, abs=1e-12) and inside is expected


@pytest.mark.parametrize("p", [THIN, GEN], ids=["thin", "general"])
@pytest.mark.parametrize("beta0, ad0", [(H + 0.1, 0.5), (H - 0.3, -1.2), (0.5, 3.0), (2.8, -0.1)])
def test_steady_turn_gamma_dot_zero_lean_acceleration(p, beta0, ad0):
    gd = steady_turn_gamma_dot(p, beta0, ad0)
    assert abs(float(model.lean_acceleration(p, beta0, ad0, gd))) < 1e-12 * (1 + abs(gd))
    sg, inside = in_domain_D(p, beta0, ad0, 0.0, gd)
    assert sg == pytest.approx(sigma(beta0 - H, 0.0, 0.0), abs=1e-9)


def test_steady_turn_gamma_dot_special_cases():
    assert steady_turn_gamma_dot(THIN, H, 0.0) == 0.0
    with pytest.raises(ValueError):
        steady_turn_gamma_dot(THIN, H + 0.1, 0.0)


# ================================================================ the control law
def test_u5_sign_choice_and_eq8_condition():
    """s0 = +1 when alpha_dot(0) > 0, else -1 (eq. 8's 'if alpha_dot(0)' means > 0)."""
    p = THIN
    s = np.array([0, 0, 0, H + 0.1, 0, 0.5, 0.1, 2.0])
    e, edd = 0.1, float(model.lean_acceleration(p, H + 0.1, 0.5, 2.0))
    V = float(lyapunov_v(e, 0.1, edd))
    for k2 in (1.0, 4.0):
        u5, _ = balance_accelerations(p, s, BalanceGains(k2=k2))
        assert float(u5) == pytest.approx(-(0.5 - (k2 * V) ** 0.25), rel=1e-14)
        s_neg = s.copy()
        s_neg[5] = -0.5
        edd_n = float(model.lean_acceleration(p, H + 0.1, -0.5, 2.0))
        Vn = float(lyapunov_v(e, 0.1, edd_n))
        u5n, _ = balance_accelerations(p, s_neg, BalanceGains(k2=k2))
        assert float(u5n) == pytest.approx(-(-0.5 + (k2 * Vn) ** 0.25), rel=1e-14)
    # the controller memory set at t = 0 by the law's init
    for ad0, expected in [(0.5, 1.0), (-0.5, -1.0), (0.0, -1.0), (1e-300, 1.0)]:
        cs = np.zeros(1)
        s0 = s.copy()
        s0[5] = ad0
        PAPER.init(s0, p.as_array(), PAPER.gain_vector(), np.zeros(1), cs)
        assert cs[0] == expected


@pytest.mark.parametrize("beta", [H, H + 0.2, 1.0])
def test_h3_guard_keeps_command_finite(beta):
    """alpha_dot = 0 makes h3 = 0: the command stays finite (no NaN/inf), and so do torques."""
    p = THIN
    g = BalanceGains()
    s = np.array([0, 0, 0, beta, 0, 0.0, 0.3, 1.0])
    u5, u6 = balance_accelerations(p, s, g)
    assert np.isfinite(u5) and np.isfinite(u6)
    h1, h2, _ = lean_jerk_coefficients(p, beta, 0.0, 1.0)
    e, edd = beta - H, float(model.lean_acceleration(p, beta, 0.0, 1.0))
    num = 3 * e + 5 * 0.3 + 3 * edd + h1 * 0.3 + h2 * u5
    assert float(u6) == pytest.approx(-num / g.h3_min, rel=1e-12)  # h3 -> +h3_min at 0
    u = np.zeros(2)
    PAPER.law(0.0, s, p.as_array(), PAPER.gain_vector(), np.zeros(1), np.ones(1), u)
    assert np.all(np.isfinite(u))
    # a tiny negative h3 is replaced by -h3_min (keeps its sign)
    s2 = s.copy()
    s2[5] = 1e-9  # h3 = -Jm sin b 1e-9 > -h3_min
    _, u6b = balance_accelerations(p, s2, g)
    h1, h2, _ = lean_jerk_coefficients(p, beta, 1e-9, 1.0)
    u5b, _ = balance_accelerations(p, s2, g)
    edd = float(model.lean_acceleration(p, beta, 1e-9, 1.0))
    num = 3 * e + 5 * 0.3 + 3 * edd + h1 * 0.3 + h2 * u5b
    assert float(u6b) == pytest.approx(num / g.h3_min, rel=1e-9)


def test_law_realises_u5_u6_through_computed_torque():
    """The registered law's torques give alpha_ddot = u5, gamma_ddot = u6 in eq. (1)."""
    p = GEN
    rng = np.random.default_rng(3)
    for _ in range(20):
        s = np.array([0, 0, 0, rng.uniform(0.5, 2.6), 0, rng.uniform(0.3, 3), rng.normal(),
                      rng.uniform(-8, 8)])
        cs = np.zeros(1)
        PAPER.init(s, p.as_array(), PAPER.gain_vector(), np.zeros(1), cs)
        u = np.zeros(2)
        PAPER.law(0.0, s, p.as_array(), PAPER.gain_vector(), np.zeros(1), cs, u)
        u5, u6 = balance_accelerations(p, s)
        acc = model.forward_dynamics(p, s[2:5], s[5:8], u)
        np.testing.assert_allclose(acc[[0, 2]], [u5, u6], rtol=1e-10, atol=1e-10)


# ============================================== closed loop: continuous control
def _start(p, beta0, ad0, bd0, dgd=0.0):
    return np.array([0.0, 0.0, 0.0, beta0, 0.0, ad0, bd0,
                     steady_turn_gamma_dot(p, beta0, ad0) + dgd])


# (beta0, alpha_dot0, beta_dot0, extra gamma_dot0 beyond the steady turn)
STARTS = [
    (H + 0.1, 0.5, 0.0, 0.0),
    (H - 0.2, -0.8, 0.0, 0.0),
    (H + 0.05, 1.0, 0.1, 0.0),
    (H - 0.1, 0.3, -0.15, 0.0),
    (H + 0.1, 0.5, 0.05, 0.5),  # beta_ddot(0) = c != 0
    (H + 0.4, 2.0, -0.2, 0.0),
]


@pytest.mark.parametrize("p", [THIN, GEN], ids=["thin", "general"])
@pytest.mark.parametrize("start", STARTS)
def test_continuous_closed_loop_follows_closed_form(p, start):
    """THE KEY TEST. Starts inside D, continuous control on the torque plant eq. (1): the lean
    error beta(t) - pi/2 follows the closed form of Sec. 4 (c = beta_ddot(0) from eq. 6) to
    1e-5 rad over 15 s; alpha_dot follows its closed form (k2 = 1), keeps its sign, and
    alpha_dot, gamma_dot decay (Prop. 1)."""
    s0 = _start(p, *start)
    sg, inside = in_domain_D(p, s0[3], s0[5], s0[6], s0[7])
    assert inside
    r = simulate(PAPER, s0, plant_params=p, duration=15.0, control_period=0)
    assert not r.fell and r.t[-1] == 15.0
    a, b = s0[3] - H, s0[6]
    c = float(model.lean_acceleration(p, s0[3], s0[5], s0[7]))
    e = r["beta"] - H
    err = np.max(np.abs(e - closed_form_lean_error(r.t, a, b, c)))
    print(f"start {start}: sigma {sg:.3f}, max |e - closed form| = {err:.1e}")
    assert err < 1e-5
    assert np.max(np.abs(e)) <= sg + 1e-9
    # eq. (8) with V = e^-2t V0: alpha_dot = e^-t ad0 + 2 s0 (V0)^(1/4) (e^-t/2 - e^-t)
    V0 = float(lyapunov_v(a, b, c))
    s_0 = 1.0 if s0[5] > 0 else -1.0
    ad = np.exp(-r.t) * s0[5] + 2 * s_0 * V0**0.25 * (np.exp(-r.t / 2) - np.exp(-r.t))
    np.testing.assert_allclose(r["alpha_dot"], ad, rtol=0, atol=1e-6)
    assert np.all(np.sign(r["alpha_dot"]) == s_0)
    # Prop. 1: alpha_dot and gamma_dot go to zero
    i_half = np.searchsorted(r.t, 7.5)
    for k in ("alpha_dot", "gamma_dot"):
        assert abs(r[k][-1]) < 0.05
        assert np.max(np.abs(r[k][-50:])) < np.max(np.abs(r[k][i_half - 50:i_half]))
    assert abs(e[-1]) < 1e-5 and abs(r["beta_dot"][-1]) < 1e-5


@pytest.mark.parametrize("k1", [0.5, 3.0])
@pytest.mark.parametrize("start", [STARTS[3], STARTS[4]])
def test_sec71_k1_follows_its_closed_form(k1, start):
    """Sec. 7.1's modified u6 (k1 != 1): the lean error follows the closed form of
    e''' = -((2+k1) e + (3+2k1) e' + (2+k1) e''), not the k1 = 1 one."""
    p = THIN
    s0 = _start(p, *start)
    r = simulate(PAPER, s0, plant_params=p, gains=BalanceGains(k1=k1), duration=15.0,
                 control_period=0)
    assert not r.fell
    a, b = s0[3] - H, s0[6]
    c = float(model.lean_acceleration(p, s0[3], s0[5], s0[7]))
    e = r["beta"] - H
    err = np.max(np.abs(e - closed_form_lean_error(r.t, a, b, c, k1=k1)))
    other = np.max(np.abs(e - closed_form_lean_error(r.t, a, b, c, k1=1.0)))
    print(f"k1={k1} {start}: err {err:.1e}, vs the k1=1 form {other:.1e}")
    assert err < 1e-5
    assert other > 1e-3
    assert np.all(np.sign(r["alpha_dot"]) == np.sign(s0[5]))


def test_negative_alpha_dot_start_keeps_sign():
    """s0 follows sign(alpha_dot(0)): a start with alpha_dot(0) < 0 steers with s0 = -1 and
    alpha_dot never crosses zero (with s0 = +1 it would have to)."""
    p = THIN
    s0 = _start(p, H + 0.1, -0.5, 0.1)
    r = simulate(PAPER, s0, plant_params=p, duration=6.0, control_period=0)
    assert not r.fell
    assert np.all(r["alpha_dot"] < 0)
    # and the mirror start gives the mirrored alpha_dot
    s1 = _start(p, H + 0.1, 0.5, 0.1)
    r1 = simulate(PAPER, s1, plant_params=p, duration=6.0, control_period=0)
    np.testing.assert_allclose(r1["alpha_dot"], -r["alpha_dot"], rtol=0, atol=1e-7)
    np.testing.assert_allclose(r1["beta"], r["beta"], rtol=0, atol=1e-7)


# ================================================ closed loop: sampled control, 1 ms
def test_sampled_control_converges():
    """The same starts with the law sampled every 1 ms (zero-order hold, RK4): all converge.
    Observed (10 s): final |beta - pi/2| <= 2.6e-5 rad, max deviation from the continuous
    closed form <= 4.6e-3 rad; asserted with margin."""
    p = THIN
    S = np.array([_start(p, *st_) for st_ in STARTS])
    b = simulate_batch(PAPER, S, plant_params=p.as_array(), duration=10.0, control_period=1e-3,
                       record_period=0.01)
    assert not b.fell.any()
    final = np.abs(b.final_state[:, 3] - H)
    dev = []
    for i, s0 in enumerate(S):
        c = float(model.lean_acceleration(p, s0[3], s0[5], s0[7]))
        e = b.trajectory[:, i, 1 + model.SB] - H
        dev.append(np.max(np.abs(e - closed_form_lean_error(b.t, s0[3] - H, s0[6], c))))
    dev = np.array(dev)
    print("sampled 1 ms: final |e|", final, "max |e - closed form|", dev)
    assert np.all(final < 1e-3)
    assert np.all(dev < 2e-2)
    assert np.all(np.abs(b.final_state[:, 5]) < 0.05)  # alpha_dot decays
    assert np.all(np.abs(b.final_state[:, 7]) < 0.5)  # gamma_dot decays
