"""Checks written for mutants that survived a mutation run (docs/testing.md lists the rest).

Each test names the behaviour the surviving mutant broke without any other test noticing.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ship_course_env.metrics import episode_metrics
from ship_course_env.paths import CourseChanges
from ship_course_env.scenarios import make_scenario
from shipcourse.benchmark.plan import DEFAULT_SEEDS_RANDOM, is_stochastic, seeds_for


@pytest.mark.parametrize(
    "name, overrides, stochastic",
    [
        ("frigate-turns", {}, False),
        ("paper", {}, False),
        ("mariner-slowdown", {}, True),  # wind only
        ("frigate-turns", {"wave_std": 1e-4}, True),  # waves only
        ("frigate-turns", {"wind_std": 1e-4}, True),
        ("frigate-turns", {"yaw_noise_std": 1e-3}, True),
        ("frigate-turns", {"yaw_rate_noise_std": 1e-3}, True),
        ("frigate-turns", {"model_error": 0.1, "model_error_random": True}, True),
        ("paper-random", {}, True),
    ],
)
def test_any_single_source_of_randomness_makes_a_scenario_stochastic(name, overrides, stochastic):
    scenario = make_scenario(name, **overrides)
    assert is_stochastic(scenario) is stochastic
    assert len(seeds_for(scenario, None)) == (DEFAULT_SEEDS_RANDOM if stochastic else 1)


def test_course_changes_reject_a_non_positive_omega_by_name():
    with pytest.raises(ValueError, match="omega must be > 0"):
        CourseChanges(omega=0.0)
    with pytest.raises(ValueError, match="one heading each"):
        CourseChanges(times=(1.0, 2.0), headings=(0.1,))


def test_episode_metrics_default_transient_is_zero():
    """Without ``transient`` the largest error counts from the first sample on."""
    t = np.arange(1, 11) * 0.1
    e = np.r_[0.5, np.zeros(9)]
    m = episode_metrics(t, e, np.zeros(10), 1.0, np.zeros(10))
    assert m["max_error"] == 0.5
    assert episode_metrics(t, e, np.zeros(10), 1.0, np.zeros(10), transient=0.2)["max_error"] == 0


@pytest.mark.parametrize("field", ["t", "error_true", "rudder", "reward", "rudder_max"])
def test_episode_metrics_names_the_bad_array(field):
    arrays = {"t": np.arange(1, 4) * 0.1, "error_true": np.zeros(3), "rudder": np.zeros(3)}
    arrays |= {"rudder_max": np.ones(3), "reward": np.zeros(3)}
    arrays[field] = np.r_[arrays[field][:2], np.nan]
    with pytest.raises(ValueError, match=rf"^{field} contains NaN"):
        episode_metrics(**arrays)


class _Full:
    """Full rudder at every step: the paper plant crashes within a fraction of a second."""

    def reset(self) -> None:
        pass

    def act(self, observation, info):
        return np.ones(1, np.float32)


def test_rollout_reports_the_crash_and_calls_the_probe_with_agent_obs_info():
    import gymnasium as gym

    from ship_course_env.rollout import rollout

    env = gym.make("ShipCourse-v0", scenario="paper")
    agent = _Full()
    seen = []

    def probe(a, obs, info):
        seen.append((a is agent, obs.shape, float(info["t"])))
        return [float(obs[0]), float(info["t"])]

    traj = rollout(env, agent, seed=0, probe=probe)
    assert traj.crashed and 0.0 < traj.crash_time == traj.t[-1] < 1.0
    assert traj.steps == len(traj.reward) and traj.reward[-1] == 0.0
    # one probe before each act and one after the last step, each given (agent, obs, info)
    assert len(seen) == traj.steps + 1 and all(s[0] and s[1] == (8,) for s in seen)
    assert traj.probes.shape == (traj.steps + 1, 2)
    np.testing.assert_array_equal(traj.probes[1:, 1], traj.t)
    assert traj.probes[0, 1] == 0.0
    assert traj.cpu_time >= 0.0 and traj.wall_time >= 0.0


def test_multisine_with_several_terms_and_its_observation_scales():
    """A three-term path (the presets use one): every term reaches ``y_d``, and the observation
    divides by the documented peaks ``H = sum |A|``, ``R = sum |A w|``, ``A = sum |A w^2|``."""
    import gymnasium as gym

    amps, omegas, phases = (0.5, 0.25, 0.125), (0.6, 1.7, 3.1), (0.1, 0.2, 0.3)
    env = gym.make(
        "ShipCourse-v0", scenario="paper", ref_amplitudes=amps, ref_omegas=omegas, ref_phases=phases
    )
    obs, info = env.reset(seed=0)
    h = max(sum(amps), 1.0)  # at least the scenario's heading_scale (1 rad on the paper case)
    r = sum(a * w for a, w in zip(amps, omegas))
    acc = sum(a * w * w for a, w in zip(amps, omegas))
    for _ in range(200):
        t = info["t"]
        y = sum(a * np.sin(w * t + p) for a, w, p in zip(amps, omegas, phases))
        y2 = -sum(a * w * w * np.sin(w * t + p) for a, w, p in zip(amps, omegas, phases))
        assert info["yaw_ref"] == pytest.approx(y, abs=1e-12)
        assert info["yaw_ref_ddot"] == pytest.approx(y2, abs=1e-11)
        assert obs[2] == pytest.approx(y / h, abs=1e-6)  # float32 observation
        assert obs[4] == pytest.approx(y2 / acc, abs=1e-6)
        assert obs[3] == pytest.approx(info["yaw_ref_dot"] / r, abs=1e-6)
        obs, _, _, _, info = env.step(np.zeros(1, np.float32))


def test_schedule_and_path_objects_are_callable_with_their_derivatives():
    from ship_course_env.schedules import PaperSinusoid, SlowDown

    phi0, phi0_dot = PaperSinusoid()(2.5)
    assert phi0 == pytest.approx(1000.0 * (np.sin(2.5 - 3.0) + 1.01), rel=1e-14)
    assert phi0_dot == pytest.approx(1000.0 * np.cos(2.5 - 3.0), rel=1e-14)
    assert SlowDown(value=2.0, speed_ratio=0.5, t_start=0.0, duration=10.0)(20.0) == (0.5, 0.0)
    y, y1, y2, y3 = CourseChanges(times=(0.0,), headings=(1.0,), omega=1.0)(2.0)
    e = np.exp(-2.0)  # step response of w^3/(s+w)^3 at w t = 2: 1 - e^-2 (1 + 2 + 2)
    assert (y, y1, y2, y3) == pytest.approx((1 - 5 * e, 2 * e, 0.0, -e), abs=1e-14)


def test_scalar_model_error_applies_to_all_three_coefficients():
    import gymnasium as gym

    env = gym.make("ShipCourse-v0", scenario="paper", model_error=0.1)
    assert env.unwrapped.scenario.model_error == (0.1, 0.1, 0.1)
    _, info = env.reset(seed=0)
    assert (info["plant_phi1"], info["plant_phi2"]) == pytest.approx((110.0, 110.0), rel=1e-15)
    assert (info["phi1"], info["phi2"]) == (100.0, 100.0)
    with pytest.raises(ValueError, match="model_error"):
        gym.make("ShipCourse-v0", scenario="paper", model_error=(0.1, 0.1))


def test_identical_values_have_exactly_zero_spread_and_their_own_mean():
    """Equal returns (a deterministic scenario): the mean is the value itself, not a
    rounded average, and the spread is exactly zero."""
    from shipcourse.benchmark.statistics import mean_std_ci

    r = mean_std_ci([0.1] * 7)  # numpy's mean of seven 0.1 is 0.09999999999999999
    assert (r["n"], r["mean"], r["std"], r["ci95"]) == (7, 0.1, 0.0, 0.0)


def test_model_error_limits_are_inclusive():
    import gymnasium as gym

    for e in (-0.9, 0.9):
        assert gym.make("ShipCourse-v0", model_error=e).unwrapped.scenario.model_error == (e,) * 3
    for e in (-0.9000001, 0.9000001):
        with pytest.raises(ValueError, match="model_error"):
            gym.make("ShipCourse-v0", model_error=e)


class _ActOnlyPD:
    """A PD law with ``act`` only (no compiled ``run_compiled``), for single and vector envs."""

    def reset(self) -> None:
        self.stats: dict[str, float] = {}

    def act(self, observation, info):
        o = np.asarray(observation, dtype=np.float64)
        return np.clip(-0.5 * o[..., :1] - 2.0 * o[..., 1:2], -1.0, 1.0).astype(np.float32)


def test_batched_act_only_agent_on_a_noisy_ship_equals_single():
    """rollout_batch's per-step path (an agent without a compiled law) on waves, wind and sensor
    noise, past a refill of the 256-step noise chunk: each ship's episode is the single env's
    (killed rollout_batch__mutmut_124, the step kernel called without the active mask)."""
    import gymnasium as gym

    from ship_course_env.rollout import rollout, rollout_batch
    from ship_course_env.vector_env import ShipCourseVectorEnv

    seeds, horizon = [7, 8, 9], 30.0
    venv = ShipCourseVectorEnv(3, "frigate-waves-random", horizon=horizon)
    batched = rollout_batch(venv, _ActOnlyPD(), seeds)
    for seed, got in zip(seeds, batched, strict=True):
        env = gym.make("ShipCourse-v0", scenario="frigate-waves-random", horizon=horizon)
        want = rollout(env, _ActOnlyPD(), seed)
        assert got.steps == want.steps == 300
        np.testing.assert_array_equal(got.action, want.action)
        np.testing.assert_array_equal(got.reward, want.reward)
        np.testing.assert_array_equal(got.columns, want.columns)


@pytest.mark.slow
def test_a_run_with_the_floor_and_a_reference_agent_draws_the_performance_profile(tmp_path):
    """The profile figure is drawn exactly when the aggregates have scores: with the floor agent
    ('zero') and a reference agent (killed run._figures__mutmut_44, the profile key misspelt)."""
    from shipcourse.benchmark.run import run_evaluation

    kwargs = {"env_kwargs": {"horizon": 1.0}, "workers": 0, "progress": False}
    res = run_evaluation(["zero", "zd"], ["paper"], 1, out_dir=tmp_path / "a", **kwargs)
    assert (tmp_path / "a" / "profile.png").stat().st_size > 0
    # the result names every file it wrote (killed _Run.finish__mutmut_49: no results.md path)
    assert res.paths["md"] == tmp_path / "a" / "results.md"
    assert all(Path(p).is_file() for p in res.paths.values())
    run_evaluation(["zd"], ["paper"], 1, out_dir=tmp_path / "b", **kwargs)
    assert (tmp_path / "b" / "summary.png").exists()
    assert not (tmp_path / "b" / "profile.png").exists()  # no floor agent: no scores


def test_nominal_copies_put_the_main_episode_on_every_map_axis():
    """The main episode of a map scenario is the level-0 cell of each axis, and on the paper
    case also the cell of its own dt (killed nominal_copies__mutmut_20 and __mutmut_42)."""
    from shipcourse.benchmark.plan import AXES
    from shipcourse.benchmark.run import nominal_copies

    eps = [
        {"sweep": "main", "scenario": s, "perturbation": {"dt": dt}, "return": r}
        for s, dt, r in (("paper", 0.001, 1.0), ("frigate-turns", 0.1, 2.0), ("mariner", 0.1, 3))
    ]
    eps.append({"sweep": "robustness", "scenario": "paper", "perturbation": {"dt": 0.01}})
    out = nominal_copies(eps, ["paper", "frigate-turns"])
    cells = [(c["scenario"], c["axis"], c["level"], c["sweep"], c["return"]) for c in out]
    want = [("paper", a, 0.001 if a == "dt" else 0.0, "robustness", 1.0) for a in AXES]
    want += [("frigate-turns", a, 0.0, "robustness", 2.0) for a in AXES if a != "dt"]
    assert cells == want
