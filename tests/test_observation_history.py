"""The plain learners' observation history, the jerk action map, the observation-history TDC
teacher and a policy that reads a history, from training to ``make_agent``."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from agents.action_map import ActionMap
from agents.observation_history import ObservationHistory, check_depth
from ship_course_env.rollout import rollout_batch
from ship_course_env.vector_env import ShipCourseVectorEnv
from shipcourse.training.warm_start import ObservationTDC, settings

JERK = ActionMap(mode="jerk", scale=0.003)
TDC = {"tdc": 0.9, "kp": 18850.0, "kd": 150.0, "rate_limit": 0.19, "rate_cap": 1.1}


def test_history_is_the_observation_and_its_rates() -> None:
    h = ObservationHistory(2, 3, 2, dt=0.5)
    first = h.push(np.array([[1.0, 2.0], [3.0, 4.0]]))
    # No history yet: the frame is repeated, so every rate is zero.
    np.testing.assert_array_equal(first, [[1, 2, 0, 0, 0, 0], [3, 4, 0, 0, 0, 0]])
    h.push(np.array([[2.0, 2.0], [3.0, 5.0]]))
    third = h.push(np.array([[4.0, 1.0], [3.0, 5.0]]))
    np.testing.assert_allclose(third[0], [4, 1, 4, -2, 2, 0])  # (o_t - o_t-1) / dt, then older
    np.testing.assert_allclose(third[1], [3, 5, 0, 0, 0, 2])
    h.restart([1])
    again = h.push(np.array([[5.0, 1.0], [7.0, 7.0]]))
    np.testing.assert_allclose(again[1], [7, 7, 0, 0, 0, 0])  # a new episode forgets the old
    np.testing.assert_allclose(again[0], [5, 1, 2, 0, 4, -2])
    bounds = h.bounds(10.0)
    assert bounds.tolist() == [10, 10, 40, 40, 40, 40]


@pytest.mark.parametrize("depth", [0, 41, 2.5, True, "2"])
def test_bad_depth_names_the_field(depth) -> None:
    with pytest.raises(ValueError, match=r"observation_history=.*\[1, 40\]"):
        check_depth(depth)


def test_jerk_map_moves_the_applied_rudder() -> None:
    obs = np.array([[0, 0, 0, 0, 0, 0.25, 0.1, 0.3]], dtype=np.float32)
    out = JERK.to_env(np.array([[0.5]]), obs, 1e-3, 50.0)
    # The yaw acceleration changes by scale * max phi0 * rudder_max * a at phi0 = max / 4.
    assert out[0, 0] == pytest.approx(0.1 + 0.003 * 0.5 / 0.25, rel=1e-6)
    assert JERK.to_env(np.array([[0.0]]), obs, 1e-3, 50.0)[0, 0] == pytest.approx(0.1)


def test_vec_history_ends_episodes_with_their_own_frames() -> None:
    from shipcourse.training.env import make_vec_env

    venv = make_vec_env("paper-random", 2, 0, "native", {"horizon": 0.005}, {"mode": "jerk",
                        "scale": 0.003}, history=2)  # fmt: skip
    assert venv.observation_space.shape == (16,)
    obs = venv.reset()
    np.testing.assert_array_equal(obs[:, 8:], 0.0)
    previous = obs
    for _ in range(5):
        obs, _, dones, infos = venv.step(np.zeros((2, 1), np.float32))
        if dones.any():
            break
        previous = obs
    assert dones.all()
    for i in range(2):
        last = infos[i]["terminal_observation"]
        assert last.shape == (16,)
        np.testing.assert_allclose(last[8:], (last[:8] - previous[i, :8]) / 1e-3, rtol=1e-4,
                                   atol=1e-3)  # fmt: skip
        np.testing.assert_array_equal(obs[i, 8:], 0.0)  # the next episode starts fresh
    venv.close()


def _run_teacher(seeds: list[int], scenario: str = "paper-random", **overrides):
    teacher = ObservationTDC.for_scenario("paper", JERK, settings(TDC))

    class Agent:
        def __init__(self, n: int) -> None:
            self.history = ObservationHistory(n, 2, 8, 1e-3)

        def reset(self) -> None:
            self.history.restart()

        def act(self, obs, info):
            return JERK.to_env(teacher(self.history.push(obs)), obs, 1e-3, 50.0)

    env = ShipCourseVectorEnv(len(seeds), scenario=scenario, **overrides)
    return [t.metrics() for t in rollout_batch(env, Agent(len(seeds)), seeds)]


def test_tdc_teacher_tracks_every_randomized_episode() -> None:
    """The teacher reads only the observation history, and keeps every ship (a memoryless law
    loses fast references from rest: the shipped plain PPO crashes benchmark seed 10008)."""
    metrics = _run_teacher(list(range(1, 25)), horizon=3.0)  # the escapes come within 0.3 s
    assert not any(m["crashed"] for m in metrics)
    assert max(m["rmse"] for m in metrics) < 0.05  # the 0.1 rad initial errors included
    canonical = _run_teacher([0], scenario="paper")[0]
    assert not canonical["crashed"] and canonical["rmse"] < 2e-4


def test_tdc_gain_estimate_is_the_true_gain_where_it_is_observable() -> None:
    """With phi0's level at the canonical one and the reference's amplitude below the heading
    scale (H = 1), the history determines the gain: the estimate is ratio x the true one."""
    teacher = ObservationTDC.for_scenario("paper", JERK, settings(TDC))
    env = gym.make("ShipCourse-v0", scenario="paper-random", phi0_level=1000.0,
                   ref_amplitude_scale=0.8)  # fmt: skip
    history = ObservationHistory(1, 2, 8, 1e-3)
    for seed in range(5):
        obs, _ = env.reset(seed=seed)
        history.restart()
        sc = env.unwrapped.episode_scenario
        true = 0.003 * 50.0 * sc.plant()[0].min_max(sc.horizon)[1] / sc.scales()[1]
        for k in range(300):
            h = history.push(obs[None])
            if k in (50, 299):
                g = teacher.gain(h[:, :8].astype(np.float64), h[:, 8:].astype(np.float64))
                assert g[0] == pytest.approx(0.9 * true, rel=2e-3), (seed, k)
            obs, _, crashed, *_ = env.step(JERK.to_env(teacher(h), obs, 1e-3, 50.0)[0])
            assert not crashed
    env.close()


def test_tdc_teacher_needs_a_history_and_the_paper_family() -> None:
    teacher = ObservationTDC.for_scenario("paper", JERK, settings(TDC))
    with pytest.raises(ValueError, match="observation_history >= 2"):
        teacher(np.zeros((1, 8)))
    with pytest.raises(ValueError, match="paper family"):
        ObservationTDC.for_scenario("frigate-turns", JERK, settings(TDC))
    with pytest.raises(ValueError, match="accel or jerk"):
        ObservationTDC.for_scenario("paper", ActionMap(mode="angle"), settings(TDC))


@pytest.mark.slow
def test_history_policy_trains_saves_and_acts(tmp_path: Path) -> None:
    """train.py with observation_history 2 and the TDC teacher: the saved policy records its
    depth, loads with make_agent on the standard env and acts; the metadata's depth must match
    its shapes."""
    from conftest import train_script

    from agents import make_agent
    from ship_course_env.rollout import rollout

    train = train_script()
    out = tmp_path / "run"
    argv = ["--algo", "ppo", "--scenario", "paper", "--vec", "native", "--env", "horizon=6.3",
            "--n-envs", "4", "--hp", "n_steps=64", "--hp", "batch_size=64", "--timesteps", "256",
            "--eval-every", "256", "--eval-episodes", "1", "--no-progress", "--out", str(out),
            "--hp", "normalize={'norm_obs': True, 'norm_reward': False, 'clip_obs': 1000.0}",
            "--hp", "observation_history=2",
            "--hp", "env_wrapper=[{agents.action_map.LearnerAction: {mode: jerk, scale: 0.003}}]",
            "--hp", "warm_start={tdc: 0.9, kp: 18850, kd: 150, rate_limit: 0.19, rate_cap: 1.1, "
            "steps: 300, n_envs: 4, epochs: 2, singular: 0.5, dagger: 1}"]  # fmt: skip
    assert train.main(argv) == 0
    meta = json.loads((out / "best.json").read_text())
    assert meta["observation_history"] == 2 and meta["observation_shape"] == [16]
    assert meta["warm_start"]["label"].startswith("behaviour cloning from the observation-history")
    assert meta["normalization"]["clip_obs"] == 1000.0
    # 2 more envs at phi0's corner; one DAgger round (the clone acting) doubles the samples.
    assert meta["warm_start"]["samples"] == 2 * 300 * (4 + 2)
    assert len(meta["warm_start"]["student_crashes"]) == 1
    env = gym.make("ShipCourse-v0", scenario="paper", horizon=0.05)
    agent = make_agent("ppo", env, path=out / "best.zip")
    traj = rollout(env, agent, seed=0)
    assert (len(traj.t) == 50 or traj.crashed) and np.isfinite(
        traj.action
    ).all()  # 2 epochs: may crash
    meta["observation_history"] = 3
    (out / "best.json").write_text(json.dumps(meta))
    with pytest.raises(
        ValueError, match=r"observation shape \(16,\) does not match the env's \(24,\)"
    ):
        make_agent("ppo", env, path=out / "best.zip")
