"""The behaviour-cloning warm start: the observation-only teacher, its settings, the clone, and a
warm-started train.py run labelled as such."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from agents.action_map import ActionMap
from ship_course_env.env import ShipCourseEnv
from shipcourse.training.warm_start import (
    ObservationPD,
    check_entry,
    check_horizon,
    clone,
    collect,
    settings,
)

ACCEL = ActionMap(mode="accel", scale=0.004)


def _teacher(kp: float = 400.0, kd: float = 40.0, rate_scale: float = 0.2 * np.pi) -> ObservationPD:
    return ObservationPD.for_scenario("paper-random", ACCEL, kp, kd, rate_scale)


def test_teacher_uses_the_canonical_constants() -> None:
    t = _teacher()
    # y_d = sin(0.2 pi t): H = 1, R = 0.2 pi, A = (0.2 pi)^2; max phi0 = 1000 (1 + 1.01).
    assert t.heading_scale == pytest.approx(1.0)
    assert t.rate_obs_scale == pytest.approx(0.2 * np.pi)
    assert t.accel_scale == pytest.approx((0.2 * np.pi) ** 2)
    assert (t.phi1, t.phi2) == (100.0, 100.0)
    assert t.authority == pytest.approx(0.004 * 50.0 * 2010.0, rel=1e-6)


def test_teacher_is_the_pd_law_on_the_observation() -> None:
    t = _teacher(kp=1000.0, kd=50.0, rate_scale=0.5)
    obs = np.array([[0.01, -0.2, 0.3, 0.9, -0.3, 0.5, 0.0, 0.0]])
    e, de, x = 0.01, -0.2 * t.rate_obs_scale, 0.5 * (-0.2 + 0.9)
    u = t.accel_scale * -0.3 - 1000.0 * e - 50.0 * de - (100.0 * x + 100.0 * x**3)
    assert t(obs)[0, 0] == pytest.approx(u / t.authority)
    big = obs.copy()
    big[0, 0] = 5.0  # a large error saturates at the action bound
    assert t(big)[0, 0] == -1.0


def test_rate_cap_bounds_the_target_rate_in_reference_units() -> None:
    """With the reference at its peak rate (obs[3] = 1) a heading error may ask for at most
    ``rate_cap`` times that rate: the rate loop's target is capped in the observation's units."""
    t = ObservationPD.for_scenario("paper", ACCEL, 1000.0, 50.0, 0.5, 0.6, rate_cap=1.2)
    obs = np.array([[-0.5, -0.1, 0.0, 1.0, 0.0, 0.5, 0.0, 0.0]])  # far behind: wants +0.6 rad/s
    r = t.rate_obs_scale
    wanted = (1.2 - 1.0) * r  # the cap, not 0.6 rad/s
    x = 0.5 * (-0.1 + 1.0)
    u = -50.0 * (-0.1 * r - wanted) - (100.0 * x + 100.0 * x**3)
    assert t(obs)[0, 0] == pytest.approx(u / t.authority)
    uncapped = ObservationPD.for_scenario("paper", ACCEL, 1000.0, 50.0, 0.5, 0.6)
    assert uncapped(obs)[0, 0] > t(obs)[0, 0]


def test_collection_horizon_must_keep_the_phi0_scale() -> None:
    check_horizon("paper-random", 7.0)  # one period of phi0 (2 pi s) and more
    for bad in (3.0, 41.0):
        with pytest.raises(ValueError, match=f"horizon={bad}"):
            check_horizon("paper-random", bad)
    assert settings({"horizon": 7.0})["horizon"] == 7.0


class _ScriptedVenv:
    """One env, reward 1 a step; the episode ends by the horizon after step 4 and by a crash
    after step 11 (SB3 VecEnv conventions)."""

    num_envs = 1

    def __init__(self) -> None:
        self.k = 0

    def reset(self) -> np.ndarray:
        return np.zeros((1, 8), np.float32)

    def step(self, action: np.ndarray) -> tuple:
        self.k += 1
        done = self.k in (5, 12)
        info = {"terminal_observation": np.zeros(8, np.float32), "TimeLimit.truncated": self.k == 5}
        return np.zeros((1, 8), np.float32), np.ones(1), np.array([done]), [info]


def test_returns_are_known_before_a_crash_and_unknown_before_the_horizon() -> None:
    """A crash ends the return; the horizon and the collection's end do not (training
    bootstraps there), so returns within the tail before them are not fitted (NaN)."""
    t = ObservationPD.for_scenario("paper", ACCEL, 1000.0, 50.0, 0.5, 0.6)
    data = collect(_ScriptedVenv(), t, 20, 0.0, 0.5, seed=0)  # tail: 10 steps at gamma 0.5
    assert np.isnan(data.returns[:5]).all()  # the horizon follows within 5 steps
    expected = [sum(0.5**j for j in range(12 - k)) for k in range(5, 12)]
    np.testing.assert_allclose(data.returns[5:12], expected)
    assert np.isnan(data.returns[12:]).all()  # the collection ends within 8 steps
    assert data.crashes == 1
    # Steps since each episode's reset; the first 3 of each counted 3 times by the fit.
    assert data.ages.tolist() == [*range(5), *range(7), *range(8)]
    rows = data.repeated_starts(3, 3)
    assert np.bincount(rows, minlength=20).tolist() == [3, 3, 3, 1, 1] + [3, 3, 3] + [1] * 4 + [
        3, 3, 3] + [1] * 5  # fmt: skip
    assert data.repeated_starts(3, 1).tolist() == list(range(20))


def test_teacher_tracks_the_canonical_episode() -> None:
    """Through the accel map on the standard env (the full horizon: the observation's scales
    are the episode's), the law tracks: after the first second's transient from rest, the error
    stays below 1 mrad in the second."""
    env = ShipCourseEnv("paper")
    obs, _ = env.reset(seed=0)
    t, worst = _teacher(), 0.0
    for k in range(2000):
        action = ACCEL.to_env(t(obs[None])[0], obs, env.unwrapped.dt, 50.0)
        obs, _, terminated, _, info = env.step(action)
        assert not terminated
        if k >= 1000:
            worst = max(worst, abs(info["error_true"]))
    assert 0.0 < worst < 1e-3


def test_teacher_needs_the_accel_map() -> None:
    with pytest.raises(ValueError, match="accel map"):
        ObservationPD.for_scenario("paper", ActionMap(mode="angle"), 1.0, 1.0, 1.0)


@pytest.mark.parametrize(
    ("entry", "message"),
    [
        ({"kq": 1}, "unknown key"),
        ([1], "must be a mapping"),
        ({"steps": 0.5}, "steps=0.5"),
        ({"kp": -1.0}, "kp=-1.0"),
        ({"noise": float("nan")}, "noise=nan"),
    ],
)
def test_bad_settings_name_the_key(entry, message: str) -> None:
    assert message in (check_entry(entry) or "")
    with pytest.raises(ValueError, match="warm_start"):
        settings(entry)


@pytest.mark.slow
def test_clone_fits_the_teacher() -> None:
    """Collected on the training env, cloned into a PPO policy: its deterministic actions follow
    the teacher's on the collected states."""
    from stable_baselines3 import PPO

    from shipcourse.training.env import make_vec_env

    action = {"mode": "accel", "scale": 0.004}
    venv = make_vec_env("paper-random", 4, 0, "native", {"horizon": 0.5}, action)
    t = _teacher()
    data = collect(venv, t, 400, 0.05, 0.9, seed=0)  # a 66-step return tail: some are known
    obs, targets, returns = data.obs, data.targets, data.returns
    assert obs.shape == (1600, 8) and targets.shape == (1600, 1)
    np.testing.assert_allclose(targets, t(obs), atol=1e-6)
    assert np.isfinite(returns).any()
    model = PPO("MlpPolicy", venv, seed=0, n_steps=64, batch_size=64)
    before = float(np.mean((model.predict(obs, deterministic=True)[0] - targets) ** 2))
    cfg = settings({"epochs": 30, "batch_size": 256, "learning_rate": 3e-3})
    losses = clone(model, obs, targets, returns, cfg, seed=0)
    after = float(np.mean((model.predict(obs, deterministic=True)[0] - targets) ** 2))
    venv.close()
    assert after < 0.2 * before and after < 1e-3, (before, after, losses)


@pytest.mark.slow
def test_warm_started_run_is_labelled(tmp_path: Path) -> None:
    """A train.py run with warm_start: the cloned policy is evaluated at step 0 and every saved
    policy's metadata carries the warm-start record (label, teacher, settings)."""
    from conftest import train_script

    train = train_script()
    out = tmp_path / "run"
    argv = ["--algo", "ppo", "--scenario", "paper", "--vec", "native", "--env", "horizon=0.2",
            "--n-envs", "4", "--hp", "n_steps=64", "--hp", "batch_size=64", "--timesteps", "256",
            "--eval-every", "256", "--eval-episodes", "1", "--no-progress", "--out", str(out),
            "--hp", "normalize=false", "--hp", "warm_start={steps: 200, n_envs: 4, epochs: 1}"]  # fmt: skip
    assert train.main(argv) == 0
    meta = json.loads((out / "metadata.json").read_text())
    best = json.loads((out / "best.json").read_text())
    for m in (meta, best):
        assert m["warm_start"]["label"].startswith("behaviour cloning")
        assert m["warm_start"]["samples"] == 800
    assert meta["eval_history"][0]["timesteps"] == 0.0


def test_warm_start_refuses_normalized_rewards_with_normalized_observations(
    tmp_path: Path, capsys
) -> None:
    """The clone's observation statistics are frozen after fitting, which would freeze the
    reward statistics too: normalized observations need norm_reward false."""
    from conftest import train_script

    train = train_script()
    argv = ["--algo", "ppo", "--scenario", "paper", "--env", "horizon=0.1", "--timesteps", "64",
            "--no-progress", "--out", str(tmp_path / "run"), "--hp", "normalize=true",
            "--hp", "warm_start={steps: 10}"]  # fmt: skip
    assert train.run(argv) == 2
    assert "norm_reward: false" in capsys.readouterr().err


@pytest.mark.slow
def test_sac_clone_and_critic_warm_up_keep_the_actor() -> None:
    """SAC: the cloned actor follows the teacher; the critic warm-up fills the replay buffer with
    the teacher's transitions, trains the critic and leaves the actor as cloned."""
    import torch as th
    from stable_baselines3 import SAC

    from shipcourse.training.env import make_vec_env
    from shipcourse.training.warm_start import warm_up_critic

    action = {"mode": "accel", "scale": 0.004}
    venv = make_vec_env("paper-random", 2, 0, "native", {"horizon": 0.5}, action)
    data = collect(venv, _teacher(), 300, 0.05, 0.99, seed=1)
    model = SAC("MlpPolicy", venv, seed=0, batch_size=64, learning_starts=0)
    cfg = settings({"epochs": 30, "batch_size": 128, "learning_rate": 3e-3})
    clone(model, data.obs, data.targets, data.returns, cfg, seed=0)
    cloned = model.predict(data.obs, deterministic=True)[0]
    assert float(np.mean((cloned - data.targets) ** 2)) < 2e-3
    actor = {k: v.clone() for k, v in model.actor.state_dict().items()}
    critic = {k: v.clone() for k, v in model.critic.state_dict().items()}
    warm_up_critic(model, data, gradient_steps=20)
    venv.close()
    assert model.replay_buffer.size() == 300  # 300 steps of 2 envs
    for k, v in model.actor.state_dict().items():
        assert th.equal(v, actor[k]), k
    assert any(not th.equal(v, critic[k]) for k, v in model.critic.state_dict().items())
