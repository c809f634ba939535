"""The environment core: API checkers, the info contract, episode ends, seeding, bad input."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import ResetNeeded
from gymnasium.utils.env_checker import check_env as gym_check_env

import ship_course_env
from ship_course_env import list_scenarios

SCENARIOS = list_scenarios()
INFO_KEYS = (
    "t",
    "yaw",
    "yaw_rate",
    "yaw_ref",
    "yaw_ref_dot",
    "yaw_ref_ddot",
    "yaw_ref_dddot",
    "error",
    "rudder",
    "phi0",
    "phi0_dot",
    "phi1",
    "phi2",
    "rudder_max",
    "crashed",
)


def make(scenario: str = "paper", **kwargs):
    return gym.make("ShipCourse-v0", scenario=scenario, **kwargs)


def run_zero_rudder(env):
    """Run one episode with the rudder at zero; return steps, the end flags and the last info."""
    env.reset(seed=0)
    steps, terminated, truncated = 0, False, False
    while not (terminated or truncated):
        _, _, terminated, truncated, info = env.step(np.zeros(1, np.float32))
        steps += 1
    return steps, terminated, truncated, info


def test_list_scenarios_has_presets_and_random_variants():
    assert {"paper", "frigate-turns", "frigate-waves", "mariner-slowdown"} <= set(SCENARIOS)
    for name in ("paper", "frigate-turns", "frigate-waves", "mariner-slowdown"):
        assert f"{name}-random" in SCENARIOS


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_env_checkers_pass_without_warnings(scenario):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # The render check also builds a render_mode="human" env; on a headless backend
        # (MPLBACKEND=Agg, as in CI) that env warns by design (test_render checks the warning).
        warnings.filterwarnings(
            "ignore", message=".*render_mode='human': matplotlib has no display"
        )
        env = make(scenario, render_mode="rgb_array")
        gym_check_env(env.unwrapped, skip_render_check=False)
        # Imported here, not at collection: it loads torch (seconds in every pytest-xdist worker).
        from stable_baselines3.common.env_checker import check_env as sb3_check_env

        sb3_check_env(env.unwrapped, warn=True)


def test_default_is_paper_section_iv():
    env = make()
    _, info = env.reset(seed=0)
    u = env.unwrapped
    assert u.scenario.name == "paper"
    assert (u.dt, u.horizon) == (0.001, 40.0)
    assert (info["phi1"], info["phi2"]) == (100.0, 100.0)
    assert info["yaw"] == info["yaw_rate"] == info["rudder"] == 0.0
    assert env.spec.max_episode_steps is None


@pytest.mark.parametrize("scenario", ["paper", "frigate-turns"])
def test_info_contract_matches_scenario_formulas(scenario):
    env = make(scenario)
    _, info = env.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(50):
        _, reward, _, _, info = env.step(rng.uniform(-0.001, 0.001, size=1).astype(np.float32))
        for key in INFO_KEYS:
            assert key in info
        assert isinstance(info["crashed"], bool)
        assert all(math.isfinite(v) for k, v in info.items() if k != "crashed")
    t = info["t"]
    if scenario == "paper":
        assert info["phi0"] == pytest.approx(1000 * (math.sin(t - 3) + 1.01), rel=1e-12)
        assert info["phi0_dot"] == pytest.approx(1000 * math.cos(t - 3), rel=1e-12)
        w = 0.2 * math.pi
        assert info["yaw_ref"] == pytest.approx(math.sin(w * t), abs=1e-14)
        assert info["yaw_ref_dot"] == pytest.approx(w * math.cos(w * t), rel=1e-12)
        assert info["yaw_ref_ddot"] == pytest.approx(-(w**2) * math.sin(w * t), abs=1e-14)
        assert info["yaw_ref_dddot"] == pytest.approx(-(w**3) * math.cos(w * t), rel=1e-12)
        assert info["rudder_max"] == 50.0
    else:
        # Frigate at 9 m/s: K = 0.18, T = 27, n3 = 0.6 (Van Amerongen's table).
        assert info["phi0"] == pytest.approx(0.18 / 27)
        assert info["phi1"] == pytest.approx(-1 / 27)
        assert info["phi2"] == pytest.approx(-0.6 / 27)
        assert info["rudder_max"] == pytest.approx(math.radians(30))
    assert info["error"] == pytest.approx(info["yaw"] - info["yaw_ref"])
    assert info["t"] == pytest.approx(50 * env.unwrapped.dt)
    assert 0.0 <= reward <= 1.0


def test_reward_formula():
    env = make("paper")
    env.reset(seed=0)
    _, reward, _, _, info = env.step(np.array([0.0], np.float32))
    e = info["error_true"]
    track = max(0.0, 1.0 - math.log1p(abs(e) / 1e-4) / math.log1p(1e4))
    expected = 0.1 + 0.9 * track - 0.1 * (info["rudder"] / 50.0) ** 2
    assert reward == pytest.approx(expected, rel=1e-12)


def test_full_rudder_paper_episode_crashes_with_finite_observation():
    env = make("paper")
    obs, _ = env.reset(seed=0)
    for _ in range(1000):
        obs, reward, terminated, truncated, info = env.step(np.array([1.0], np.float32))
        assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs)
        if terminated or truncated:
            break
    assert terminated and not truncated
    assert info["crashed"] is True
    assert reward == 0.0
    assert 0.0 < info["crash_time"] <= info["t"] < 0.1
    assert abs(info["yaw_rate_true"]) <= 10.0  # last finite state, before the escape
    with pytest.raises(ResetNeeded):
        env.step(np.array([0.0], np.float32))


def test_zero_rudder_survives_paper_episode():
    env = make("paper", dt=0.01, substeps=100)
    steps, terminated, truncated, info = run_zero_rudder(env)
    assert truncated and not terminated and steps == 4000
    assert info["t"] == pytest.approx(40.0)


@pytest.mark.parametrize("dt", [0.005, 0.003])
def test_truncates_at_horizon_for_any_dt(dt):
    env = make("paper", dt=dt, substeps=max(1, round(dt / 1e-4)), horizon=2.0)
    steps, _, truncated, info = run_zero_rudder(env)
    assert truncated and steps == math.ceil(2.0 / dt - 1e-9)
    assert info["t"] >= 2.0 - 1e-9
    assert env.unwrapped.dt == dt and env.unwrapped.horizon == 2.0


@pytest.mark.parametrize("scenario", ["paper-random", "frigate-waves-random", "mariner-slowdown"])
def test_same_seed_same_trajectory(scenario):
    def rollout(seed):
        env = make(scenario)
        obs, _ = env.reset(seed=seed)
        env.action_space.seed(seed)
        trace = [obs]
        for _ in range(300):
            obs, r, term, trunc, info = env.step(env.action_space.sample() * 1e-4)
            trace.append(np.concatenate([obs, [r, info["yaw_true"], info["rudder"]]]))
            if term or trunc:
                break
        return np.concatenate(trace)

    a, b, c = rollout(7), rollout(7), rollout(8)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_randomized_variant_draws_parameters_within_ranges():
    env = make("paper-random")
    seen = set()
    for seed in range(5):
        env.reset(seed=seed)
        sc = env.unwrapped.episode_scenario
        assert 800 <= sc.phi0_schedule.level <= 1200
        assert 0.5 <= sc.ref_amplitude_scale <= 1.5
        seen.add(sc.phi0_schedule.phase)
    assert len(seen) == 5


def test_slowdown_phi0_falls_two_orders_of_magnitude():
    env = make("mariner-slowdown")
    _, info = env.reset(seed=0)
    first = info["phi0"]
    _, _, _, info = run_zero_rudder(env)
    assert first / info["phi0"] == pytest.approx(100.0, rel=1e-9)


def test_model_error_changes_plant_not_nominal_info():
    env = make("frigate-turns", model_error=0.2)
    _, info = env.reset(seed=0)
    assert info["phi1"] == pytest.approx(-1 / 27)
    assert info["plant_phi1"] == pytest.approx(1.2 * -1 / 27)
    a = make("frigate-turns")
    b = make("frigate-turns", model_error=0.2)
    a.reset(seed=0)
    b.reset(seed=0)
    for _ in range(100):
        _, _, _, _, ia = a.step(np.array([1.0], np.float32))
        _, _, _, _, ib = b.step(np.array([1.0], np.float32))
    assert ib["yaw_rate_true"] > ia["yaw_rate_true"] * 1.1


def test_model_error_random_draws_per_episode():
    env = make("paper", model_error=0.1, model_error_random=True)
    drawn = set()
    for seed in range(3):
        env.reset(seed=seed)
        err = env.unwrapped.episode_scenario.model_error
        assert all(abs(e) <= 0.1 for e in err)
        drawn.add(err)
    assert len(drawn) == 3


def test_steering_gear_limits_on_frigate():
    env = make("frigate-turns")
    env.reset(seed=0)
    u = env.unwrapped.scenario
    previous = 0.0
    for k in range(200):
        action = np.array([1.0 if (k // 50) % 2 == 0 else -1.0], np.float32)
        _, _, _, _, info = env.step(action)
        assert abs(info["rudder"]) <= u.rudder_max + 1e-12
        assert abs(info["rudder"] - previous) <= u.rudder_rate_max * u.dt + 1e-12
        previous = info["rudder"]
    assert max(abs(previous), u.rudder_max) == pytest.approx(u.rudder_max)


def test_rate_mode_integrates_rudder_rate():
    env = make("paper", action_mode="rate", rate_action_scale=100.0)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([0.5], np.float32))
    assert info["rudder"] == pytest.approx(0.5 * 100.0 * 0.001)


def test_waves_scenario_disturbs_the_ship():
    calm, rough = make("frigate-turns"), make("frigate-waves")
    calm.reset(seed=1)
    rough.reset(seed=1)
    for _ in range(300):
        _, _, _, _, ic = calm.step(np.zeros(1, np.float32))
        _, _, _, _, ir = rough.step(np.zeros(1, np.float32))
    assert ic["yaw_true"] == 0.0
    assert abs(ir["yaw_true"]) > 1e-4
    assert ir["yaw"] != ir["yaw_true"]  # sensor noise on the measurement


def test_render_rgb_array_headless():
    env = make("frigate-turns", render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.array([0.3], np.float32))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 0
    env.close()
    assert ship_course_env.ShipCourseEnv.metadata["render_fps"] > 0


# ---- bad input --------------------------------------------------------------------------
@pytest.mark.parametrize(
    "action, match",
    [
        (np.array([np.nan], np.float32), "finite"),
        (np.array([np.inf], np.float32), "finite"),
        (np.array([0.1, 0.2], np.float32), "shape"),
        (np.zeros((1, 1), np.float32), "shape"),
        ("left", "numeric"),
        (b"1", "dtype"),
        (True, "dtype"),
        (np.array(["0.1"]), "dtype"),
        (np.array([True]), "dtype"),
        (np.array([1], dtype=object), "dtype"),
        (np.array([1 + 0j]), "dtype"),
    ],
)
def test_bad_actions_raise_value_error(action, match):
    env = make()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)


def test_out_of_range_action_is_clipped():
    env = make("frigate-turns")
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([7.0], np.float32))
    assert info["action"] == 1.0


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"scenario": "atlantis"}, "valid: paper, paper-random"),
        ({"dt": 0.0}, r"dt=0.0: allowed range is \(0.0"),
        ({"dt": -1e-3}, "dt"),
        ({"horizon": 0}, "horizon"),
        ({"rudder_max": -1.0}, "rudder_max"),
        ({"rudder_rate_max": -2.0}, "rudder_rate_max"),
        ({"substeps": 2.5}, "substeps"),
        ({"dt": "fast"}, "must be a number"),
        ({"wave_std": float("nan")}, "wave_std"),
        ({"warp_drive": 1}, "unknown parameter 'warp_drive'"),
        ({"action_mode": "torque"}, "action_mode"),
        ({"model_error": 2.0}, "model_error"),
        ({"scenario": "frigate-turns", "speed": 30.0}, "speed"),
        ({"render_mode": "ascii"}, "render_mode"),
    ],
)
def test_bad_configuration_raises_at_make(kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make("ShipCourse-v0", **kwargs)


def test_reset_options_validated():
    env = make()
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(seed=0, options={"teleport": True})
    _, info = env.reset(seed=0, options={"initial_yaw": 0.05})
    assert info["yaw"] == 0.05


def test_step_before_reset_raises():
    env = ship_course_env.ShipCourseEnv()
    with pytest.raises(ResetNeeded):
        env.step(np.zeros(1, np.float32))


def test_dt_override_keeps_the_internal_step():
    assert gym.make("ShipCourse-v0", dt=0.01).unwrapped.scenario.substeps == 100
    assert (
        gym.make("ShipCourse-v0", scenario="frigate-turns", dt=0.5).unwrapped.scenario.substeps
        == 25
    )
    assert gym.make("ShipCourse-v0", dt=0.01, substeps=7).unwrapped.scenario.substeps == 7


def test_rate_limited_rudder_without_servo_never_passes_its_limit():
    # rudder0 + sign * gap used to round one ulp past rudder_max (found by the property suite).
    env = make(
        "frigate-turns",
        servo_time_constant=0.0,
        dt=10.0,
        substeps=1,
        horizon=20.0,
        initial_yaw=-100.0,
    )
    env.reset(seed=0)
    for a in (-0.5, 1.0):
        _, reward, _, _, info = env.step(np.array([a], np.float32))
        assert abs(info["rudder"]) <= info["rudder_max"]
        assert reward >= 0.0
    assert info["rudder"] == info["rudder_max"]
