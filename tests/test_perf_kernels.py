"""Speed-motivated kernels and engines give the same numbers: polynomial sin/cos, the
scalar-argument kernels, and the lane engine for Prop. 1 (bit for bit with the generic
template, through both of its entry points: blocks of LANES runs, and one lane per run
for batches smaller than a block)."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from numba import njit

from gyrover import Params, model
from gyrover import elementary as el
from gyrover.batch import LANES, compile_engine, lanes_cover, rollout_numba
from gyrover.control import balance as bal
from gyrover.control import get_controller
from gyrover.control.balance import steady_turn_gamma_dot
from gyrover.sim import make_batch_spec, rollout_numpy

P = Params()
FIELDS = ("final_state", "fell", "t_fall", "max_abs_lean_error", "final_input", "reason",
          "t_end")


@pytest.mark.parametrize("lo, hi", [(-1.0, 1.0), (0.3, 2.9), (-100.0, 100.0), (-1e5, 1e5),
                                    (1e6, 1e8)])
def test_sincos_within_two_ulp_of_libm(lo, hi):
    x = np.random.default_rng(0).uniform(lo, hi, 200_000)
    s, c = model.sincos_k(x)
    # numpy's sin/cos are themselves within ~1 ulp (and CPU-dependent): a tolerance, not bits
    for mine, ref in ((s, np.sin(x)), (c, np.cos(x))):
        assert np.max(np.abs(mine - ref)) <= 2.3e-16
        assert np.max(np.abs(mine - ref) / np.spacing(np.abs(ref))) <= 2.0


def test_sincos_special_points():
    for k in range(-8, 9):
        s, c = model.sincos_k(k * math.pi / 2)
        assert abs(s - math.sin(k * math.pi / 2)) < 1e-15
        assert abs(c - math.cos(k * math.pi / 2)) < 1e-15
    s, c = model.sincos_k(0.0)
    assert s == 0.0 and c == 1.0


@njit
def _sincos_loop(x):
    out = np.empty((2, x.size))
    for i in range(x.size):
        out[0, i], out[1, i] = model.sincos_k(x[i])
    return out


def test_sincos_numba_equals_numpy_bitwise():
    x = np.random.default_rng(1).uniform(-60, 60, 50_000)
    s, c = model.sincos_k(x)
    o = _sincos_loop(x)
    np.testing.assert_array_equal(o[0], s)
    np.testing.assert_array_equal(o[1], c)


def test_scalar_kernels_equal_array_kernels():
    rng = np.random.default_rng(2)
    n = 50
    b, ad, bd, gd = (rng.uniform(0.3, 2.8, n), rng.normal(size=n), rng.normal(size=n),
                     rng.normal(size=n) * 5)
    u1, u2 = rng.normal(size=n), rng.normal(size=n)
    p = P.as_array()
    sb, cb = model.sincos_k(b)
    args = (p[0], p[1], p[2], p[3], p[4])
    for a, r in zip(model.accelerations_s_k(*args, sb, cb, ad, bd, gd, u1, u2),
                    model.accelerations_k(p, b, ad, bd, gd, u1, u2), strict=True):
        np.testing.assert_array_equal(a, r)
    for a, r in zip(model.computed_torque_s_k(*args, sb, cb, ad, bd, gd, u1, u2),
                    model.computed_torque_k(p, b, ad, bd, gd, u1, u2), strict=True):
        np.testing.assert_array_equal(a, r)
    s = np.stack([np.zeros(n), np.zeros(n), rng.normal(size=n), b, np.zeros(n), ad, bd, gd])
    ds = np.empty_like(s)
    model.torque_deriv_k(p[:, None], s, np.stack([u1, u2]), ds)
    acc = model.accelerations_k(p[:, None], b, ad, bd, gd, u1, u2)
    for j, a in zip((5, 6, 7), acc, strict=True):
        np.testing.assert_array_equal(ds[j], a)
    g = bal.BalanceGains(k1=2.0, k2=0.5)
    s0 = np.where(ad > 0, 1.0, -1.0)
    u = bal.balance_torques_s_k(*args, b, ad, bd, gd, g.k1, g.k2, s0, g.h3_min)
    u5, u6 = bal.balance_accelerations_k(p[:, None], s, g.k1, g.k2, s0, g.h3_min)
    ref = model.computed_torque_k(p[:, None], b, ad, bd, gd, u5, u6)
    np.testing.assert_array_equal(u[0], ref[0])
    np.testing.assert_array_equal(u[1], ref[1])
    # cos 2b through sin/cos: the corrected h's agree with the closed form to rounding
    h1, _, _ = bal.lean_jerk_coefficients(P, b, ad, gd)
    Gm, Im, Jm = P.Gm, P.Im, P.Jm
    ref_h1 = Gm * np.sin(b) - Im * np.cos(2 * b) * ad**2 - Jm * np.cos(b) * ad * gd
    # a closed form through numpy's own sin/cos and another operation order: rounding only
    np.testing.assert_allclose(h1, ref_h1, rtol=1e-13, atol=1e-13)


def _spec(n, duration=1.5, record=None, max_step=1e-3, seed=3, beta_min=0.3):
    rng = np.random.default_rng(seed)
    c = get_controller("balance", "paper")
    s0 = np.zeros((n, 8))
    s0[:, 2] = rng.uniform(-3, 3, n)
    s0[:, 3] = math.pi / 2 + rng.uniform(-1.1, 1.1, n)  # some of them fall
    s0[:, 5] = rng.choice([-1, 1], n) * rng.uniform(0.05, 1.5, n)
    s0[:, 6] = rng.uniform(-1, 1, n)
    s0[:, 7] = steady_turn_gamma_dot(P, s0[:, 3], s0[:, 5])
    pp = np.repeat(P.as_array()[None], n, 0)
    pp[:, 0] *= rng.uniform(0.9, 1.1, n)  # true mass differs from the controller's
    g = np.repeat(c.gain_vector()[None], n, 0)
    g[:, 0] = rng.uniform(1, 3, n)
    g[:, 1] = rng.uniform(0.5, 2, n)
    return make_batch_spec(c, s0, plant_params=pp, ctrl_params=P.as_array(), gains=g,
                           duration=duration, record_period=record, max_step=max_step,
                           beta_min=beta_min)


@pytest.mark.parametrize("n, record, max_step", [(13, 0.1, 1e-3), (8, None, 5e-4),
                                                 (1, 0.05, 1e-3), (LANES, None, 1e-3),
                                                 (2 * LANES + 7, 0.1, 1e-3),
                                                 (LANES + 3, None, 5e-4)])
def test_lane_engine_equals_generic_bit_for_bit(n, record, max_step):
    spec = _spec(n, record=record, max_step=max_step)
    assert lanes_cover(spec)
    a = rollout_numba(spec, lanes=True)
    b = rollout_numba(spec, lanes=False)
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    if record:
        np.testing.assert_array_equal(a.trajectory, b.trajectory)
        np.testing.assert_array_equal(a.t, b.t)
    if n > 1:
        assert a.fell.any() and not a.fell.all()  # both branches exercised


@pytest.mark.parametrize("record", [0.1, None])
def test_lane_engine_refills_ended_lanes_bit_for_bit(record):
    # all blocks in one range (one thread; with two, a small batch's ranges are single
    # blocks): the lanes of runs that fall take the next runs at their sample 0
    spec = _spec(3 * LANES + 5, record=record)
    n_threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        a = rollout_numba(spec, lanes=True)
    finally:
        numba.set_num_threads(n_threads)
    b = rollout_numba(spec, lanes=False)
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    if record:
        np.testing.assert_array_equal(a.trajectory, b.trajectory)
    # exercised: runs falling while the range has runs waiting (at least the last
    # block's)
    assert a.fell[:2 * LANES].sum() >= 8 and not a.fell.all()


def test_lane_engine_matches_numpy_reference():
    spec = _spec(LANES + 11, duration=1.0, record=0.1)
    a = rollout_numba(spec, lanes=True)
    b = rollout_numpy(spec)
    for f in FIELDS:  # the same kernels in both: the same bits (docs/numerics.md)
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)


def test_lane_engine_only_for_what_it_covers():
    import dataclasses

    from gyrover.engine.lanes import prop1_lanes_cover

    spec = _spec(3)
    assert lanes_cover(spec) and prop1_lanes_cover(spec)
    from gyrover.tasks import get_task

    c = get_controller("position", "paper")
    other = make_batch_spec(c, np.zeros((2, 8)) + [0, 0, 0, math.pi / 2, 0, 0, 0, 0],
                            plant_params=P.as_array(), duration=0.1,
                            distance=get_task("position").distance, ref=[0.0, 0.0])
    # declared lanes, not Prop. 1's shapes: the generic lane driver
    assert lanes_cover(other) and not prop1_lanes_cover(other)
    with_goal = make_batch_spec(spec.controller, spec.s0, plant_params=P.as_array(),
                                duration=0.1, distance=get_task("position").distance,
                                ref=[0.0, 0.0])
    assert lanes_cover(with_goal) and not prop1_lanes_cover(with_goal)
    undeclared = dataclasses.replace(other, controller=dataclasses.replace(c, lanes=False))
    assert not lanes_cover(undeclared)
    assert compile_engine(spec).kind == "lanes"
    assert compile_engine(spec, lanes=False).kind == "per-run"
    assert compile_engine(other, lanes=True).kind == "lanes"  # the generic driver
    assert compile_engine(other).kind == "per-run"  # fewer runs than a generic block
    assert compile_engine(undeclared).kind == "per-run"
    with pytest.raises(ValueError, match="lane driver"):
        compile_engine(undeclared, lanes=True)


@njit
def _pow2_frexp_loop(a, x):
    p = np.empty(a.size)
    for i in range(a.size):
        p[i] = el._pow2_k(a[i])
    m, e = np.empty(x.size), np.empty(x.size)
    for i in range(x.size):
        m[i], e[i] = el._frexp_k(x[i])
    return p, m, e


def test_compiled_pow2_and_frexp_bit_casts_equal_the_exact_scalings():
    # compiled on one run's floats, _pow2_k and _frexp_k read and write the bits of the
    # double (exp_k, log_k: 10x fewer operations); numpy keeps the exact scalings. Both
    # are exact, so every result must be the same bits, over the whole domain of each
    a = np.arange(-1023.0, 1024.0)
    rng = np.random.default_rng(5)
    x = np.concatenate([
        np.ldexp(rng.uniform(1, 2, 6000), rng.integers(-1074, 1024, 6000)),
        5e-324 * np.arange(1, 2000.0),  # subnormals
        [2.2250738585072014e-308, 2.225073858507201e-308, 1.7976931348623157e308, 1.0,
         np.nextafter(1.0, 2.0), np.nextafter(1.0, 0.0), np.sqrt(2.0)],
    ])
    x = x[np.isfinite(x) & (x > 0)]
    p, m, e = _pow2_frexp_loop(a, x)
    np.testing.assert_array_equal(p, el._pow2_sq_k(a))
    np.testing.assert_array_equal(p, np.ldexp(1.0, a.astype(int)))
    mr, er = el._frexp_sc_k(x)
    np.testing.assert_array_equal(m, mr)
    np.testing.assert_array_equal(e, er)
    # and the functions built on them, numba against numpy
    xs = np.concatenate([rng.uniform(-745, 709, 20000), rng.uniform(-1, 1, 20000),
                         rng.uniform(1e-300, 1, 5000)])
    ys, ls = _exp_log_loop(xs)
    np.testing.assert_array_equal(ys, el.exp_k(xs))
    np.testing.assert_array_equal(ls, el.log_k(np.abs(xs)))


@njit
def _exp_log_loop(x):
    y, lg = np.empty(x.size), np.empty(x.size)
    for i in range(x.size):
        y[i] = el.exp_k(x[i])
        lg[i] = el.log_k(np.abs(x[i]))
    return y, lg


def test_per_run_driver_same_bits_with_hp_as_tuple_or_array():
    # the per-run driver hands the kernels hp as a tuple when it is short (compiled for
    # its length) and as the array row when longer than HP_TUPLE_MAX: the same bits
    from gyrover.engine.compiled import HP_TUPLE_MAX, per_run_engine, rollout_compiled
    from gyrover.hardware import Realism, build_robot

    c = get_controller("balance", "paper")
    robot = build_robot("torque", Realism.preset("paper"))  # reads 61 hp entries
    rng = np.random.default_rng(7)
    s0 = np.zeros((6, 8))
    s0[:, 3] = math.pi / 2 + rng.uniform(-0.3, 0.3, 6)
    s0[:, 5] = rng.uniform(0.2, 1.0, 6)
    s0[:, 7] = steady_turn_gamma_dot(P, s0[:, 3], s0[:, 5])
    kw = dict(plant_params=P.as_array(), robot=robot, duration=0.5, record_period=0.01)
    short = make_batch_spec(c, s0, **kw)
    long_hp = np.concatenate([short.hp[0], np.zeros(HP_TUPLE_MAX + 1 - short.hp.shape[1])])
    long = make_batch_spec(c, s0, hw_params=long_hp, **kw)
    assert per_run_engine(short) is not per_run_engine(long)
    a, b = rollout_compiled(short, lanes=False), rollout_compiled(long, lanes=False)
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    np.testing.assert_array_equal(a.trajectory, b.trajectory)
