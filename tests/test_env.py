"""The Gymnasium environment HexFail-v0: the same compiled flight as fly, step by step from Python."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import hexfail_mj.env  # noqa: F401 - registers HexFail-v0
from hexfail_mj.analysis.airframe import PAPER
from hexfail_mj.analysis.controller import make_controller
from hexfail_mj.env.hexfail import CRASH_PENALTY, HexFailEnv, failure_sets
from hexfail_mj.sim.flight import FlightConfig, fly


def _paper_policy(p, setpoint, failed):
    """The paper's law (Figure 4) on the observation: Omega_r = trim + G Delta x of the configuration the
    failure mask says, as normalised thrusts u = Omega^2 / omega_max^2."""
    ctrls = {
        False: make_controller((), p, setpoint=setpoint),
        True: make_controller(tuple(i - 1 for i in failed), p, setpoint=setpoint, best_effort=True),
    }

    def act(obs):
        c = ctrls[bool(obs[12:].any())]
        omega_r = np.clip(c.omega_r_bar + c.G @ obs[:12], 0.0, c.omega_r_max)
        return omega_r**4 / p.omega_max**2

    return act


def test_check_env_passes():
    env = gym.make("HexFail-v0", fail="1,3,5", duration_s=1.0, at_s=0.2, render_mode="rgb_array", width=96,
                   height=72)  # fmt: skip
    check_env(env.unwrapped)
    env.reset(seed=1)
    frame = env.render()
    assert frame.shape == (72, 96, 3) and frame.dtype == np.uint8 and frame.std() > 0


def test_paper_controller_through_the_env_is_fly():
    """The paper's controller, acting on the observation (state error and detected failure mask), flies
    the trajectory fly's compiled controller flies, to 1e-9 m; the record and the metrics are fly's."""
    p = PAPER
    cfg = dict(at_s=0.5, duration_s=1.5, detect_delay_s=0.02)
    env = HexFailEnv(fail="1,3,5", **cfg)
    obs, info = env.reset(seed=0)
    assert info["failed"] == (1, 3, 5) and info["detected"] == ()
    act = _paper_policy(p, np.array([0.0, 0.0, -2.0, 0.0]), (1, 3, 5))
    steps, detected_at = 0, None
    while True:
        obs, reward, terminated, truncated, info = env.step(act(obs))
        steps += 1
        if info["detected"] and detected_at is None:
            detected_at = info["t_s"]
        if terminated or truncated:
            break
    assert truncated and not terminated and steps == 1501
    assert detected_at == pytest.approx(0.52)
    rec, ref = env.record(), fly(FlightConfig(failed=(1, 3, 5), **cfg))
    assert rec.x.shape == ref.x.shape
    np.testing.assert_allclose(rec.x, ref.x, atol=1e-9)
    from hexfail_mj.results.metrics import flight_metrics

    assert flight_metrics(rec)["final_yaw_rate_rad_s"] == pytest.approx(flight_metrics(ref)["final_yaw_rate_rad_s"])


def test_reset_seed_is_deterministic_and_draws_failures():
    """reset(seed) fixes the failure set and the random start offset; the same actions then give the same
    observations; another seed draws another episode."""
    env = HexFailEnv(fail=["1", "1,3", "1,3,5", "none"], duration_s=0.3, at_s=0.1, offset_scale=1.0)
    rng = np.random.default_rng(5)
    actions = rng.uniform(0.1, 0.2, size=(50, 6))

    def episode(seed):
        obs, info = env.reset(seed=seed)
        out = [obs]
        for a in actions:
            obs, *_ = env.step(a)
            out.append(obs)
        return info["failed"], np.array(out)

    f1, o1 = episode(3)
    f2, o2 = episode(3)
    assert f1 == f2
    np.testing.assert_array_equal(o1, o2)
    draws = {episode(s)[0] for s in range(12)}
    assert len(draws) >= 3


def test_crash_is_terminated_with_the_penalty():
    """All rotors off: the vehicle falls to the floor, the episode terminates with the crash penalty."""
    env = HexFailEnv(fail="none", duration_s=5.0, altitude_m=0.5)
    env.reset(seed=0)
    for _ in range(5000):
        obs, reward, terminated, truncated, info = env.step(np.zeros(6))
        if terminated or truncated:
            break
    assert terminated and info["end_reason"] == "ground_contact" and reward < CRASH_PENALTY / 2
    with pytest.raises(RuntimeError, match="the episode has ended"):
        env.step(np.zeros(6))


def test_bad_options():
    with pytest.raises(ValueError, match="motor 7 does not exist"):
        HexFailEnv(fail="7")
    with pytest.raises(ValueError, match="render_mode"):
        HexFailEnv(render_mode="human")
    assert failure_sets("all", PAPER)[0] == (1,) and len(failure_sets("all", PAPER)) == 12


def test_env_takes_any_airframe():
    """HexFail-v0 with an octocopter: the action and the failure mask are sized by its 8 rotors, motors are
    numbered 1..8, and gymnasium's env checker passes."""
    env = gym.make("HexFail-v0", fail="1,2", airframe="octo-x", at_s=0.3, duration_s=0.6).unwrapped
    assert env.action_space.shape == (8,) and env.observation_space.shape == (20,)
    check_env(gym.make("HexFail-v0", fail="1,2", airframe="octo-x", at_s=0.3, duration_s=0.6).unwrapped,
              skip_render_check=True)  # fmt: skip
    obs, info = env.reset(seed=0)
    assert info["failed"] == (1, 2) and obs.shape == (20,)
    with pytest.raises(ValueError, match="motor 9 does not exist"):
        HexFailEnv(fail="9", airframe="octo-x")


def _fly_env(env, actions):
    """Reset (seed 0) and step ``actions(k)`` until the episode ends; the record."""
    env.reset(seed=0)
    k, done = 0, False
    while not done:
        _, _, terminated, truncated, _ = env.step(actions(k))
        done, k = terminated or truncated, k + 1
    return env.unwrapped.record()


@pytest.mark.parametrize(
    "controller, fields",
    [("paper", {}), ("indi", {}), ("paper-actuator", {"controller": "paper", "lqr": "actuator"}), ("px4", {})],
)
def test_a_built_in_controller_flies_the_env_and_zero_residuals_are_fly(controller, fields):
    """HexFailEnv(controller=...) flies that built-in controller, re-planned at each detection (the
    residual detector, a sequential loss), the action a residual on its command: zero actions fly ``fly``'s
    flight of that controller bit for bit (issue 21: the environment accepts every built-in controller)."""
    spec = dict(failures="1@0.3,3@0.5", at_s=0.3, duration_s=0.8, detect="residual")
    env = HexFailEnv(fail="1@0.3,3@0.5", at_s=0.3, duration_s=0.8, detect="residual", controller=controller)
    assert env.action_space.low.tolist() == [-1.0] * 6 and env.action_space.high.tolist() == [1.0] * 6
    rec = _fly_env(env, lambda k: np.zeros(6))
    ref = fly(FlightConfig(**spec, **{"controller": controller, **fields}))
    np.testing.assert_array_equal(rec.x, ref.x)
    np.testing.assert_array_equal(rec.omega_cmd, ref.omega_cmd)
    assert rec.detections == ref.detections and [d["motors"] for d in ref.detections] == [[1], [3]]


def test_the_residual_adds_to_the_thrust_fraction():
    """A residual du on motor 2 makes its first command the controller's thrust fraction plus du:
    (Omega / omega_max)^2 = u + du (T = u b omega_max^2); the other motors' commands are the controller's;
    a residual that takes a motor below zero thrust commands it 0 and counts as saturated."""
    env = HexFailEnv(fail="none", duration_s=0.05, controller="paper")
    du = np.zeros(6)
    du[1] = 0.1
    rec = _fly_env(env, lambda k: du)
    ref = fly(FlightConfig(duration_s=0.05))
    w = PAPER.omega_max
    assert (rec.omega_cmd[0, 1] / w) ** 2 == pytest.approx((ref.omega_cmd[0, 1] / w) ** 2 + 0.1, rel=1e-12)
    np.testing.assert_array_equal(np.delete(rec.omega_cmd[0], 1), np.delete(ref.omega_cmd[0], 1))
    cut = _fly_env(HexFailEnv(fail="none", duration_s=0.05, controller="paper"), lambda k: -np.eye(6)[0])
    assert cut.omega_cmd[0, 0] == 0.0 and cut.saturated[0] and not ref.saturated[0]


def test_check_env_passes_with_a_built_in_controller():
    check_env(HexFailEnv(fail="1,3,5", at_s=0.1, duration_s=0.3, controller="indi"), skip_render_check=True)


def test_a_controller_the_env_cannot_take():
    with pytest.raises(ValueError, match=r"^controller='pid': a built-in controller \(paper, px4, none, indi, "
                       r"paper-actuator\) whose command the action corrects, or None \(the agent is the controller\)$"):
        HexFailEnv(controller="pid")
    with pytest.raises(ValueError, match="give the controller once"):
        HexFailEnv(controller="paper-actuator", lqr="actuator")
