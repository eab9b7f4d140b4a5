"""Gymnasium environments: check_env on every one, the vector env equals single envs bit for
bit (seeds s + i, next-step autoreset), a gyrover law as a policy equals the simulator."""

from __future__ import annotations

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from gyrover.interop.gym_env import ENVS, ControllerPolicy, GyroverVectorEnv
from gyrover.scenario import ScenarioError

IDS = [i for i, d in ENVS.items() if d.task != "stand"]  # the disk's (Stand: test_gym_stand)
# the mode the issue calls "vector_based" (Gymnasium 1.0-1.2) is "vector_entry_point" in 1.4
_VM = gym.envs.registration.VectorizeMode
VEC = getattr(_VM, "VECTOR_ENTRY_POINT", None) or _VM.VECTOR_BASED


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("obs", ["state", "sensors", "estimate"])
def test_check_env(env_id, obs):
    env = gym.make(env_id, obs=obs, duration=0.5)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_check_env_on_the_paper_hardware():
    for env_id in IDS:
        env = gym.make(env_id, realism="paper", obs="sensors", duration=0.3)
        check_env(env.unwrapped, skip_render_check=True)
        o, _ = env.reset(seed=3)
        assert o.shape == (8,) and np.all(np.isfinite(o))


def _rollout_single(env_id, seeds, actions, **kw):
    """N single envs with next-step autoreset done by hand, as the vector env does."""
    out = []
    for i, sd in enumerate(seeds):
        env = gym.make(env_id, **kw).unwrapped
        o, _ = env.reset(seed=sd)
        rows, need_reset = [(o, 0.0, False, False)], False
        for a in actions[:, i]:
            if need_reset:
                o, _ = env.reset()
                rows.append((o, 0.0, False, False))
                need_reset = False
                continue
            o, r, te, tr, _ = env.step(a)
            rows.append((o, r, te, tr))
            need_reset = te or tr
        out.append(rows)
        env.close()
    return out


@pytest.mark.parametrize("env_id,kw", [
    ("gyrover/Balance-v0", dict(duration=0.3)),
    ("gyrover/Position-v0", dict(duration=0.25)),
    ("gyrover/Line-v0", dict(duration=0.25, obs="estimate")),
    ("gyrover/Balance-v0", dict(duration=0.2, realism="paper", obs="sensors")),
])
def test_vector_env_equals_single_envs_bit_for_bit(env_id, kw):
    n, steps, seed = 4, 70, 11
    rng = np.random.default_rng(0)
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode=VEC, **kw)
    assert isinstance(venv.unwrapped, GyroverVectorEnv)
    lim = venv.single_action_space.high
    actions = rng.uniform(-1.5, 1.5, size=(steps, n, 2)) * lim  # beyond the limits: clipped
    o, _ = venv.reset(seed=seed)
    vrows = [[(o[i], 0.0, False, False)] for i in range(n)]
    for a in actions:
        o, r, te, tr, _ = venv.step(a)
        for i in range(n):
            vrows[i].append((o[i], r[i], te[i], tr[i]))
    venv.close()
    srows = _rollout_single(env_id, [seed + i for i in range(n)], actions, **kw)
    resets = 0
    for i in range(n):
        for (vo, vr, vte, vtr), (so, sr, ste, s_tr) in zip(vrows[i], srows[i], strict=True):
            assert np.array_equal(vo, so)
            assert vr == sr and vte == ste and vtr == s_tr
            resets += bool(vtr or vte)
    assert resets >= n  # every env was truncated (and autoreset) at least once


@pytest.mark.parametrize("env_id", ["gyrover/Balance-v0", "gyrover/Stand-v0"])
def test_one_call_steps_all_envs(env_id):
    """Each vector step is one call of the engine's compiled step over all envs (on its
    threads: disjoint ranges of the same call), not a loop over single envs; the full
    robot (its own end checks) never in lanes."""
    from gyrover.engine.step import BatchStep

    venv = gym.make_vec(env_id, num_envs=5, vectorization_mode=VEC)
    bs = venv.unwrapped._core.bs
    assert isinstance(bs, BatchStep)
    assert not (bs.lanes and env_id == "gyrover/Stand-v0")
    step_kernel = bs._lane_fn if bs.lanes else bs._fn[0]
    calls = []
    inner = bs._run

    def spy(fn, *a, **kw):
        calls.append((fn is step_kernel, a[0].shape[0]))
        inner(fn, *a, **kw)

    bs._run = spy
    venv.reset(seed=0)
    for _ in range(3):
        venv.step(np.zeros((5, 2)))
    assert calls[1:] == [(True, 5)] * 3  # calls[0]: the observation at the reset


def test_prop1_as_policy_equals_gyrover_simulate():
    from gyrover import Params
    from gyrover.control import get_controller
    from gyrover.sim import simulate

    env = gym.make("gyrover/Balance-v0", start_noise=0.0, duration=2.0).unwrapped
    o, _ = env.reset(seed=0)
    pol = ControllerPolicy("balance", "paper")
    obs = [o]
    done = False
    while not done:
        o, r, te, tr, info = env.step(pol(o)[0])
        obs.append(o)
        done = te or tr
    assert tr and not te
    res = simulate(get_controller("balance", "paper"), obs[0], plant_params=Params(),
                   duration=2.0, control_period=0.01, max_step=1e-3, record_period=0.01,
                   engine="numba")
    ref = res.data[:, 1:9]
    assert ref.shape == (len(obs), 8)
    np.testing.assert_allclose(np.array(obs), ref, rtol=0, atol=1e-10)


def test_actions_clipped_to_motor_limits_and_rewards_written_out():
    env = gym.make("gyrover/Balance-v0", start_noise=0.0).unwrapped
    o, _ = env.reset(seed=0)
    o2, r, te, tr, info = env.step(np.array([10.0, -10.0]))
    np.testing.assert_array_equal(info["applied_action"], [3.0, -3.0])
    e = o2[3] - np.pi / 2
    assert r == pytest.approx(1 - (e / (np.pi / 2 - 0.3)) ** 2 - 0.01 * 2, abs=1e-15)
    p = gym.make("gyrover/Position-v0", start_noise=0.0).unwrapped
    assert list(p.action_space.high) == [4.0, 20.0]
    p.reset(seed=0)
    d0 = p._core.D[0]
    o, r, *_ = p.step(np.array([0.0, 5.0]))
    assert r == pytest.approx(d0 - np.hypot(o[0], o[1]), abs=1e-12)


def test_bad_arguments():
    with pytest.raises(ScenarioError, match="unknown key"):
        gym.make("gyrover/Balance-v0", wheels=2)
    with pytest.raises(ValueError, match="gains"):
        gym.make("gyrover/Balance-v0", k1=2.0)
    with pytest.raises(ValueError, match="obs"):
        gym.make("gyrover/Balance-v0", obs="pixels")
    with pytest.raises(ScenarioError, match="finite"):
        gym.make("gyrover/Position-v0", goal_x=float("nan"))
    with pytest.raises(ValueError, match="start_noise"):
        gym.make("gyrover/Balance-v0", start_noise=-1.0)


@pytest.mark.parametrize("code", [
    "import gymnasium, gyrover; gymnasium.make('gyrover/Balance-v0')",
    "import gymnasium; gymnasium.make('gyrover:gyrover/Position-v0')",
    # gyrover first (isort's order for a project named after it): the import hook
    "import gyrover, sys; assert 'gymnasium' not in sys.modules\n"
    "import gymnasium as gym; gym.make('gyrover/Balance-v0')\n"
    "gym.make_vec('gyrover/Line-v0', num_envs=2, vectorization_mode='vector_entry_point')\n"
    "assert not any(type(f).__name__ == '_AfterGymnasium' for f in sys.meta_path)",
])
def test_registration_when_gyrover_is_imported(code):
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_import_gyrover_does_not_import_gymnasium():
    r = subprocess.run([sys.executable, "-c", "import sys, gyrover; "
                        "assert 'gymnasium' not in sys.modules and 'numba' not in sys.modules"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_with_a_realism_the_estimate_stays_near_the_state():
    # at the old 10 ms default the encoder tracker diverged (w dt = 1): the estimates reached
    # 1e30 within 0.5 s; with a realism the default period is 5 ms, where it is stable
    from gyrover.interop.gym_env import ENV_CONTROL_PERIOD_HW

    est = gym.make("gyrover/Balance-v0", realism="paper", obs="estimate", duration=3.0)
    core = est.unwrapped._core
    assert core.Tc == ENV_CONTROL_PERIOD_HW
    pol = ControllerPolicy("balance", "improved", control_period=core.Tc)
    obs, _ = est.reset(seed=1)
    worst = 0.0
    for _ in range(int(3.0 / core.Tc)):
        obs, _, te, tr, _ = est.step(pol(obs[None])[0])
        true = core.S[0, :8]
        worst = max(worst, abs(obs[7] - true[7]), abs(obs[3] - true[3]))
        if te or tr:
            break
    assert tr and not te and np.all(np.isfinite(obs))
    assert worst < 0.5  # gamma_dot [rad/s] and beta [rad] estimates against the truth
    with pytest.raises(ScenarioError, match="est_enc_bandwidth .* unstable"):
        gym.make("gyrover/Balance-v0", realism="paper", control_period=0.01)
