"""gyrover/Stand-v0, the full robot standing: check_env, the vector env equals single envs
bit for bit, zero torques end the episode by the robot's own end check, and the full
robot's standstill LQR (gyrover.full.control) as a policy stands and equals the rollout of
``gyrover run stand --controller lqr --robot full`` bit for bit."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from gyrover.full.params import FullParams
from gyrover.interop.gym_env import (
    STAND_ACTION_NAMES,
    STAND_CONTROL_PERIOD,
    STAND_CONTROL_PERIOD_HW,
    STAND_OBS_NAMES,
    STAND_SENSOR_NAMES,
    GyroverVectorEnv,
    StandLQRPolicy,
)
from gyrover.scenario import ScenarioError

ID = "gyrover/Stand-v0"
_VM = gym.envs.registration.VectorizeMode
VEC = getattr(_VM, "VECTOR_ENTRY_POINT", None) or _VM.VECTOR_BASED


def test_check_env_and_the_spaces():
    env = gym.make(ID, duration=0.1)
    check_env(env.unwrapped, skip_render_check=True)
    fp = FullParams()
    assert env.observation_space.shape == (len(STAND_OBS_NAMES),) == (14,)
    assert STAND_ACTION_NAMES == ("tau_d", "tau_t")
    np.testing.assert_array_equal(env.action_space.high,
                                  [fp.drive_torque_max, fp.tilt_torque_max])
    o, info = env.reset(seed=1)
    assert o.shape == (14,) and info["end_reason"] == "" and info["t"] == 0.0
    assert abs(o[3] - (math.pi / 2 + 0.05)) <= 0.05  # the task's start, perturbed
    env.close()


@pytest.mark.parametrize("kw", [dict(obs="estimate"), dict(realism="paper", obs="estimate"),
                                dict(realism="paper", obs="state"), dict(obs="sensors"),
                                dict(realism="paper", obs="sensors")])
def test_check_env_with_sensors_and_estimates(kw):
    env = gym.make(ID, duration=0.05, **kw)
    check_env(env.unwrapped, skip_render_check=True)
    assert env.unwrapped._core.Tc == (STAND_CONTROL_PERIOD_HW if "realism" in kw
                                      else STAND_CONTROL_PERIOD)
    env.close()


def test_the_estimate_is_the_state_on_the_ideal_robot_and_near_it_on_paper():
    o_state, _ = gym.make(ID, obs="state").reset(seed=4)
    o_est, _ = gym.make(ID, obs="estimate").reset(seed=4)
    np.testing.assert_array_equal(o_est, o_state)
    env = gym.make(ID, realism="paper", obs="estimate").unwrapped
    env.reset(seed=4)
    for _ in range(50):
        o, *_ = env.step(np.array([0.0, 0.2]))
    true = env._core.S[0, :14]
    assert not np.array_equal(o, true)  # noise, quantisation, estimator lag
    i = [STAND_OBS_NAMES.index(n) for n in ("beta", "theta", "beta_a")]
    np.testing.assert_allclose(o[i], true[i], atol=0.02)


def test_the_raw_readings():
    """obs="sensors": the disk's eight readings of Balance-v0, then the swing, gimbal and
    flywheel encoders; exact on the ideal robot; on the paper hardware quantised to their
    counts (one count of the truth), the gyros and tilt sensor near the rates and lean."""
    from gyrover.hardware.kernels import gyro_true_k

    assert STAND_SENSOR_NAMES[8:] == ("enc_swing", "enc_gimbal", "enc_flywheel")
    env = gym.make(ID, obs="sensors").unwrapped
    assert env.observation_space.shape == (11,)
    o, _ = env.reset(seed=4)
    for _ in range(20):
        o, *_ = env.step(np.array([0.0, 0.2]))
    s = env._core.S[0]
    q = [STAND_OBS_NAMES.index(n) for n in ("theta", "beta_a", "gamma_a")]
    np.testing.assert_array_equal(o[8:], s[q])
    np.testing.assert_array_equal(o[:3], np.array(gyro_true_k(s[:8, None]))[:, 0])
    np.testing.assert_array_equal(o[[4, 5, 6, 7]], [s[4], s[0], s[1], 1.0])

    env = gym.make(ID, realism="paper", obs="sensors").unwrapped
    env.reset(seed=4)
    for _ in range(200):
        o, *_ = env.step(np.array([0.0, 0.2]))
    core = env._core
    s = core.S[0]
    for j, name in ((8, "theta"), (9, "beta_a"), (10, "gamma_a")):
        count = 2 * math.pi / core.bs.hp[0, core._cpr[j - 8]]  # counts per revolution
        assert o[j] / count == pytest.approx(round(o[j] / count), abs=1e-6), name
        assert o[j] <= s[STAND_OBS_NAMES.index(name)] < o[j] + count, name  # the last count
    assert abs(o[1] - s[STAND_OBS_NAMES.index("beta_dot")]) < 0.05  # the roll gyro
    assert abs(o[3] - s[STAND_OBS_NAMES.index("beta")]) < 0.02  # the tilt sensor


def _episodes_single(seeds, actions, **kw):
    """N single envs with next-step autoreset done by hand, as the vector env does."""
    out = []
    for i, sd in enumerate(seeds):
        env = gym.make(ID, **kw).unwrapped
        o, _ = env.reset(seed=sd)
        rows, again = [(o, 0.0, False, False, "")], False
        for a in actions[:, i]:
            if again:
                o, _ = env.reset()
                rows.append((o, 0.0, False, False, ""))
                again = False
                continue
            o, r, te, tr, info = env.step(a)
            rows.append((o, r, te, tr, str(info["end_reason"])))
            again = te or tr
        out.append(rows)
        env.close()
    return out


@pytest.mark.parametrize("kw", [
    dict(duration=0.04),  # 20 steps: truncations and autoresets
    dict(duration=0.02, realism="paper", obs="estimate"),  # per-episode noise seeds
    dict(duration=0.02, realism="paper", obs="sensors"),  # and the camera's start reading
])
def test_vector_env_equals_single_envs_bit_for_bit(kw):
    n, steps, seed = 4, 60, 5
    rng = np.random.default_rng(2)
    venv = gym.make_vec(ID, num_envs=n, vectorization_mode=VEC, **kw)
    assert isinstance(venv.unwrapped, GyroverVectorEnv)
    lim = venv.single_action_space.high
    actions = rng.uniform(-1.5, 1.5, size=(steps, n, 2)) * lim  # beyond the limits: clipped
    actions[:, 0] = [0.0, lim[1]]  # env 0: full tilt torque, ends by its own checks
    o, _ = venv.reset(seed=seed)
    vrows = [[(o[i], 0.0, False, False, "")] for i in range(n)]
    for a in actions:
        o, r, te, tr, info = venv.step(a)
        for i in range(n):
            vrows[i].append((o[i], r[i], te[i], tr[i], str(info["end_reason"][i])))
    venv.close()
    srows = _episodes_single([seed + i for i in range(n)], actions, **kw)
    ends = []
    for i in range(n):
        for (vo, vr, vte, vtr, ve), (so, sr, ste, s_tr, se) in zip(vrows[i], srows[i],
                                                                    strict=True):
            assert np.array_equal(vo, so)
            assert vr == sr and vte == ste and vtr == s_tr and ve == se
            ends.append(ve if vte else "truncated" if vtr else None)
    assert "truncated" in ends
    assert {"tilt rate", "tilt range"} & set(ends)  # env 0 ended by the robot's check


def test_zero_torques_end_by_the_robots_own_check():
    """No tilt torque: the free gimbal precesses and the episode ends by the robot's
    tilt-rate limit (a fall or another end reason would also end it; which one is the
    finding)."""
    env = gym.make(ID, start_noise=0.0, duration=2.0)
    env.reset(seed=0)
    done, n = False, 0
    while not done:
        o, r, te, tr, info = env.step(np.zeros(2))
        done, n = te or tr, n + 1
    assert te and not tr
    assert info["end_reason"] == "tilt rate" and not info["fell"]
    # the check ends the run at the sample of the last action, before it is integrated
    # (as the rollout's t_end): the clock did not advance in the terminating step
    assert info["t"] == pytest.approx((n - 1) * STAND_CONTROL_PERIOD) and info["t"] < 1.0
    assert abs(o[STAND_OBS_NAMES.index("beta_a_dot")]) > FullParams().tilt_rate_max


def _lqr_episode(env, pol):
    o, _ = env.reset(seed=0)
    obs, acts, done = [o], [], False
    while not done:
        a = pol(o)[0]
        o, r, te, tr, info = env.step(a)
        obs.append(o)
        acts.append(info["applied_action"])
        done = te or tr
    return np.array(obs), np.array(acts), te, tr, info


def test_the_standstill_lqr_as_a_policy_stands_and_equals_the_rollout():
    """gyrover.full.control's LQR evaluated outside on the observations, through the env,
    gives the bits of the engine's rollout with the LQR on board (simulate_full of the
    scenario stand/lqr): the same plant step, end check and hold."""
    from gyrover.full.robot import build_full_robot
    from gyrover.full.run import load_full_scenario, simulate_full

    duration = 3.0
    env = gym.make(ID, start_noise=0.0, duration=duration).unwrapped
    obs, acts, te, tr, info = _lqr_episode(env, StandLQRPolicy())
    assert tr and not te and info["end_reason"] == ""
    beta = obs[:, STAND_OBS_NAMES.index("beta")]
    assert np.max(np.abs(beta[-50:] - math.pi / 2)) < 1e-3  # settled upright
    env.close()
    Tc = STAND_CONTROL_PERIOD
    sc = load_full_scenario("stand", "lqr", overrides={"control_period": Tc,
                                                       "duration": duration})
    f = sc.full
    rb = build_full_robot(f.params, f.onboard, kind="torque", K=f.K, period=Tc)
    r = simulate_full(sc.controller, rb, sc.s0, ctrl_params=sc.params.as_array(),
                      duration=duration, control_period=Tc, max_step=sc.sim.max_step,
                      record_period=Tc)
    ref = np.stack([r.column(n) for n in STAND_OBS_NAMES], axis=-1)
    assert ref.shape == obs.shape
    np.testing.assert_array_equal(obs, ref)
    np.testing.assert_array_equal(acts[:, 0], r.column("tau_d")[:-1])
    np.testing.assert_array_equal(acts[:, 1], r.column("tau_t")[:-1])


def test_the_lqr_sampled_at_10_ms_or_5_ms_does_not_stand():
    """A finding kept as a test: the LQR is a continuous-time design. Held for 10 ms it
    drives the tilt past its rate limit at once; held for 5 ms it keeps the robot up but
    in a limit cycle that saturates the tilt motor (hence Stand-v0's 2 ms default, where
    it settles: the test above)."""
    env = gym.make(ID, start_noise=0.0, duration=2.0, control_period=0.01).unwrapped
    _, _, te, tr, info = _lqr_episode(env, StandLQRPolicy())
    assert te and info["end_reason"] == "tilt rate" and info["t"] < 0.1
    env = gym.make(ID, start_noise=0.0, duration=3.0, control_period=0.005).unwrapped
    obs, acts, te, tr, info = _lqr_episode(env, StandLQRPolicy())
    assert tr and not te
    last = slice(-200, None)  # the last second
    assert np.max(np.abs(acts[last, 1])) == FullParams().tilt_torque_max  # saturated
    beta = obs[last, STAND_OBS_NAMES.index("beta")]
    assert np.max(np.abs(beta - math.pi / 2)) > 5e-3  # not settled


def test_the_lqr_on_the_paper_hardware():
    """realism = paper at its 1 ms default: the LQR stands on the true state and on the
    estimate. At 2 ms the full robot's joint trackers diverge (third order, triple pole at
    300 rad/s, w dt = 0.6: the theta and beta_a estimates overflowed and the run ended
    non-finite within 4 s, while the true state still stood), so such an environment is
    refused (tests/test_hardware.py, the tracker bound)."""
    for obs in ("state", "estimate"):
        env = gym.make(ID, realism="paper", obs=obs, start_noise=0.0, duration=2.0)
        _, _, te, tr, info = _lqr_episode(env.unwrapped, StandLQRPolicy())
        assert tr and not te, (obs, info)
    with pytest.raises(ScenarioError, match="est_joint_bandwidth .* unstable"):
        gym.make(ID, realism="paper", start_noise=0.0, duration=5.0, control_period=0.002)


def test_bad_arguments():
    with pytest.raises(ValueError, match="obs"):
        gym.make(ID, obs="pixels")
    with pytest.raises(ScenarioError, match="does not apply to the full robot"):
        gym.make(ID, realism="paper", act_drive_torque_max=1.0)  # the disk's actuators
    with pytest.raises(ScenarioError, match="realism"):
        gym.make(ID, realism="gold")
    with pytest.raises(ValueError, match="inner_loop"):
        gym.make(ID, inner_loop="direct")
    with pytest.raises(ScenarioError, match="unknown key 'q_lean'"):
        gym.make(ID, q_lean=3.0)  # gains: the agent is the controller
    with pytest.raises(ScenarioError, match="unknown key"):
        gym.make(ID, m=3.0)  # the full robot has per-body masses
    with pytest.raises(ScenarioError, match="finite"):
        gym.make(ID, beta0=float("nan"))
    with pytest.raises(ValueError, match="start_noise"):
        gym.make(ID, start_noise=float("inf"))
