"""Residual learners: the law, the shipped policies and a tiny training run of each learner."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import ship_course_env  # noqa: F401  (registers ShipCourse-v0)
from agents import make_agent
from agents.action_map import ActionMap
from agents.base import info_matrix
from agents.residual import LEARNERS, POLICY_OBS_SIZE, ResidualLaw
from ship_course_env.batch import INFO_FLOAT_KEYS

MODELS = Path(__file__).resolve().parent.parent / "models"


def zd_and_law_actions(law: ResidualLaw, spec: str, action: float, scenario: str = "paper"):
    """ZD's actions and the law's commands on the same states (ZD driving the ship)."""
    env = gym.make("ShipCourse-v0", scenario=scenario)
    zd = make_agent(spec, env)
    zd.reset()
    obs, info = env.reset(seed=3)
    out = np.zeros(1)
    ours, theirs = [], []
    for _ in range(300):
        a = zd.act(obs, info)
        law.commands(np.array([action]), info_matrix(info, 1), out)
        ours.append(np.float32(out[0]))
        theirs.append(a[0])
        obs, _, terminated, truncated, info = env.step(a)
        assert not (terminated or truncated)
    return np.array(ours), np.array(theirs)


@pytest.mark.parametrize("gamma", [5.0, 50.0])
def test_zero_residual_commands_exactly_the_zd_law(gamma):
    ours, theirs = zd_and_law_actions(ResidualLaw(gamma=gamma), f"zd:gamma={gamma}", 0.0)
    assert np.array_equal(ours, theirs)


def test_zero_residual_equals_zd_on_a_ship():
    law = ResidualLaw(gamma=0.2, authority=3e-4, hold=5, error_scale=3.5e-5)
    ours, theirs = zd_and_law_actions(law, "zd:gamma=0.2", 0.0, "frigate-turns")
    assert np.array_equal(ours, theirs)


def test_gain_law_picks_the_gain_on_a_log_scale():
    law = ResidualLaw(kind="gain", gamma_min=5.0, gamma_max=80.0)
    # a = 0 is the geometric middle of [5, 80]: gamma = 20.
    ours, theirs = zd_and_law_actions(law, "zd:gamma=20", 0.0)
    assert np.allclose(ours, theirs, rtol=1e-6, atol=1e-7)


def test_residual_moves_the_command_by_its_authority():
    env = gym.make("ShipCourse-v0", scenario="paper")
    _, info = env.reset(seed=0)
    law = ResidualLaw(gamma=5.0, authority=40.0)
    rows = info_matrix(info, 1)
    base, pushed = np.zeros(1), np.zeros(1)
    law.commands(np.array([0.0]), rows, base)
    law.commands(np.array([0.5]), rows, pushed)
    expected = 0.5 * 40.0 / info["phi0"] / info["rudder_max"]
    assert pushed[0] - base[0] == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize(
    "bad",
    [{"kind": "rudder"}, {"gamma": -1.0}, {"authority": float("nan")}, {"hold": 0},
     {"gamma_min": 50.0, "gamma_max": 5.0}, {"power": 0.5}, {"stack": 0}, {"stack": 1.5}],
)  # fmt: skip
def test_bad_law_parameters_raise_naming_the_field(bad):
    with pytest.raises(ValueError, match=next(iter(bad)) if "gamma_min" not in bad else "gamma"):
        ResidualLaw(**bad)


def test_accel_action_map_divides_by_the_observed_phi0_fraction():
    amap = ActionMap(mode="accel", scale=0.002)
    obs = np.zeros((3, 8), dtype=np.float32)
    obs[:, 5] = [1.0, 0.1, 1e-6]
    out = amap.to_env(np.array([[0.5], [0.5], [0.5]]), obs, 0.001, 50.0)
    assert out[:, 0] == pytest.approx([0.001, 0.01, 1.0], rel=1e-6)  # the last one saturates


def shipped_residual_policies() -> list[tuple[str, str]]:
    out = []
    for meta_path in sorted(MODELS.glob("*.json")):
        meta = json.loads(meta_path.read_text())
        if meta.get("learner") in LEARNERS and meta_path.with_suffix(".zip").exists():
            out.append((meta["learner"], meta["scenario"]))
    return out


@pytest.mark.parametrize(("learner", "scenario"), shipped_residual_policies())
def test_shipped_residual_policies_load_and_act(learner, scenario):
    env = gym.make("ShipCourse-v0", scenario=scenario)
    agent = make_agent(learner, env)
    assert agent.uses_model and agent.spec == learner
    assert agent.metadata["residual_law"]["gamma"] == agent.law.gamma
    agent.reset()
    obs, info = env.reset(seed=5)
    for _ in range(25):
        a = agent.act(obs, info)
        assert a.shape == (1,) and np.all(np.isfinite(a)) and np.all(np.abs(a) <= 1.0)
        obs, _, terminated, _, info = env.step(a)
        assert not terminated
    venv = gym.make_vec("ShipCourse-v0", num_envs=3, scenario=scenario)
    batched = make_agent(learner, venv)
    batched.reset()
    obs, info = venv.reset(seed=5)
    a = batched.act(obs, info)
    assert a.shape == (3, 1)
    assert a[0, 0] == agent.__class__(env).act(*env.reset(seed=5))[0]  # ship 0 = the single env


def test_at_least_the_paper_residual_policy_is_shipped():
    assert ("ppo-residual", "paper") in shipped_residual_policies()


TINY = {
    "ppo": {"n_envs": 2, "n_steps": 32, "batch_size": 32, "n_epochs": 1},
    "sac": {"n_envs": 2, "learning_starts": 16, "batch_size": 16, "buffer_size": 1000},
}


@pytest.mark.parametrize("learner", sorted(LEARNERS))
def test_tiny_training_run_of_each_learner(learner, tmp_path):
    import yaml

    from agents.residual import RESIDUAL_AGENTS
    from shipcourse.training.residual import block_name, load_block, train

    algo = LEARNERS[learner][0]
    block = load_block(learner, "paper")
    block.update(TINY[algo], n_selection=1, eval_kwargs={"horizon": 0.2})
    block["env_kwargs"] = {"scenario": "paper-random", "horizon": 0.2}
    config = tmp_path / f"{algo}.yml"
    config.write_text(yaml.safe_dump({block_name(learner, "paper"): block}))
    run = train(learner, "paper", 0, tmp_path / "run", 128, 64, config, progress=False)
    assert run["steps"] >= 128 and len(run["eval_history"]) >= 2
    meta = json.loads((tmp_path / "run" / "best.json").read_text())
    size = ResidualLaw.from_dict(block["residual_law"]).obs_size
    assert meta["learner"] == learner and meta["observation_shape"] == [size]
    env = gym.make("ShipCourse-v0", scenario="paper")
    agent = RESIDUAL_AGENTS[learner](env, path=tmp_path / "run" / "best.zip")
    assert agent.act(*env.reset(seed=0)).shape == (1,)


def test_ppo_evaluations_fall_between_rollouts_on_whole_rollouts(tmp_path):
    """--eval-every is rounded to whole rollouts (2 envs x 64 steps = 128) and no two
    evaluations see the same model."""
    from shipcourse.training.cli import main

    out = tmp_path / "run"
    argv = ["--algo", "ppo", "--scenario", "frigate-turns", "--env", "horizon=2",
            "--eval-episodes", "1", "--n-envs", "2", "--hp", "n_steps=64", "--hp",
            "batch_size=64", "--timesteps", "512", "--eval-every", "200", "--out", str(out)]  # fmt: skip
    assert main([*argv, "--no-progress"]) == 0
    steps = [int(h["timesteps"]) for h in json.loads((out / "metadata.json").read_text())[
        "eval_history"]]  # fmt: skip
    assert steps[:2] == [256, 512] and all(s % 128 == 0 for s in steps)
    assert len(set(steps)) == len(steps)


def test_error_limit_is_zd_within_the_limit_and_zd_at_the_limit_beyond():
    """Base law with a clipped heading error: bit for bit ZD while |e| <= limit; beyond it, ZD
    evaluated as if the ship were at the limit (only the gamma^2 term changes)."""
    law = ResidualLaw(gamma=200.0, error_limit=0.005)
    env = gym.make("ShipCourse-v0", scenario="paper")
    _, info = env.reset(seed=0)
    rows = info_matrix(info, 1)
    zd = ResidualLaw(gamma=200.0)
    col = {k: i for i, k in enumerate(INFO_FLOAT_KEYS)}
    ours, theirs = np.zeros(1), np.zeros(1)
    for e in (0.0, 0.004, -0.005, 0.02, -0.3):
        moved = rows.copy()
        moved[0, col["yaw"]] = rows[0, col["yaw_ref"]] - e
        law.commands(np.zeros(1), moved, ours)
        at_limit = moved.copy()
        at_limit[0, col["yaw"]] = rows[0, col["yaw_ref"]] - np.clip(e, -0.005, 0.005)
        zd.commands(np.zeros(1), at_limit, theirs)
        assert ours[0] == theirs[0]
        if abs(e) <= 0.005:
            zd.commands(np.zeros(1), moved, theirs)
            assert ours[0] == theirs[0]
        else:  # the clip changed the command by gamma^2 (|e| - limit) / phi0 of yaw acceleration
            zd.commands(np.zeros(1), moved, theirs)
            shift = 200.0**2 * (abs(e) - 0.005) / info["phi0"] / info["rudder_max"]
            assert abs(ours[0] - theirs[0]) == pytest.approx(shift, rel=1e-6)  # unsaturated


@pytest.mark.parametrize("bad", [-0.01, float("nan"), 11.0])
def test_bad_error_limit_raises(bad):
    with pytest.raises(ValueError, match="error_limit"):
        ResidualLaw(error_limit=bad)


def test_base_agent_is_the_zero_residual_and_zd_without_a_limit():
    from agents.residual import ResidualBaseAgent

    env = gym.make("ShipCourse-v0", scenario="paper")
    base = ResidualBaseAgent(env, ResidualLaw(gamma=50.0))
    zd = make_agent("zd:gamma=50", env)
    zd.reset()
    obs, info = env.reset(seed=3)
    for _ in range(100):
        a = zd.act(obs, info)
        assert base.act(obs, info)[0] == a[0]
        obs, _, _, _, info = env.step(a)


def test_action_cost_is_subtracted_per_control_interval():
    """Training's action cost: the reward of a decision is the env's, summed over the held
    intervals, minus ``hold * action_cost * a^2`` (the same ships, the same dynamics)."""
    from shipcourse.training.residual import ResidualVecEnv

    law = ResidualLaw(gamma=200.0, error_limit=0.005)
    rewards = []
    for cost in (0.0, 0.3):
        env = ResidualVecEnv(law, "paper-random", 2, seed=4, action_cost=cost)
        env.reset()
        env.step_async(np.array([[0.5], [-0.2]]))
        _, r, done, _ = env.step_wait()
        assert not done.any()
        rewards.append(r.astype(np.float64))
        env.close()
    expected = law.hold * 0.3 * np.array([0.25, 0.04])
    np.testing.assert_allclose(rewards[0] - rewards[1], expected, rtol=1e-5)
    with pytest.raises(ValueError, match="action_cost"):
        ResidualVecEnv(law, "paper-random", 1, action_cost=-1.0)


@pytest.mark.parametrize("learner", ["ppo-residual", "sac-residual"])
def test_zero_action_init_starts_at_the_base_law(learner):
    """zero_action_init: the untrained deterministic policy outputs a = 0 on any input (the base
    law); without it SAC's default init does not."""
    from shipcourse.training.residual import ResidualVecEnv, load_block, make_model

    block = load_block(learner, "paper")
    law = ResidualLaw.from_dict(block["residual_law"])
    env = ResidualVecEnv(law, "paper-random", 2, seed=0)
    obs = np.random.default_rng(0).uniform(-3, 3, (64, POLICY_OBS_SIZE)).astype(np.float32)
    for zero in (True, False):
        model = make_model(learner, env, dict(block, zero_action_init=zero), seed=1)
        action, _ = model.predict(obs, deterministic=True)
        if zero:
            assert np.all(action == 0.0)
        elif learner == "sac-residual":
            assert np.abs(action).max() > 1e-3
    env.close()


def _shipped_law(learner: str, scenario: str) -> ResidualLaw:
    from agents.learned import MODELS_DIR

    meta = MODELS_DIR / f"{learner.replace('-', '_')}-{scenario}.json"
    return ResidualLaw.from_dict(json.loads(meta.read_text())["residual_law"])


@pytest.mark.parametrize(
    ("learner", "scenario", "horizon"),
    [
        ("ppo-residual", "paper", 2.0),
        ("ppo-gain", "paper", 2.0),
        ("ppo-gain", "frigate-turns", 60.0),
    ],
)
def test_base_spec_runs_the_episodes_of_the_base_agent(learner, scenario, horizon):
    """The scripted row ``law.base_spec`` (compiled rollout) and ResidualBaseAgent (the law with
    the action held at 0, one Python call a step) give the same episodes, bit for bit."""
    from agents.residual import ResidualBaseAgent, policy_base_spec
    from ship_course_env.rollout import rollout_batch

    law = _shipped_law(learner, scenario)
    spec = policy_base_spec(learner, f"{scenario}-random")
    assert spec == law.base_spec and spec.startswith("zd:gamma=")
    seeds = [10_000, 10_001, 10_002]
    runs = []
    for build in (lambda env: make_agent(spec, env), lambda env: ResidualBaseAgent(env, law)):
        env = gym.make_vec(
            "ShipCourse-v0", num_envs=3, scenario=f"{scenario}-random", horizon=horizon
        )
        runs.append(rollout_batch(env, build(env), seeds))
    for scripted, base in zip(*runs):
        assert scripted.steps == base.steps > 100
        np.testing.assert_array_equal(scripted.yaw_true, base.yaw_true)
        np.testing.assert_array_equal(scripted.rudder, base.rudder)


def test_paper_base_spec_is_the_clipped_zd_and_error_limit_is_a_zd_parameter():
    from agents.residual import policy_base_spec

    spec = policy_base_spec("ppo-residual", "paper")
    assert spec == "zd:gamma=250,error_limit=0.004"
    env = gym.make("ShipCourse-v0", scenario="paper")
    agent = make_agent(spec, env)
    assert agent.error_limit == 0.004 and agent.gamma == 250.0
    with pytest.raises(ValueError, match="error_limit"):
        make_agent("zd:error_limit=-1", env)
    # ppo-gain's base is the gain of action 0: the geometric mean of its range
    law = ResidualLaw(kind="gain", gamma_min=0.05, gamma_max=0.8)
    assert law.base_spec == "zd:gamma=0.2"


@pytest.mark.parametrize(
    ("learner", "scenario", "horizon"),
    [
        ("ppo-residual", "paper-random", 0.5),
        ("sac-residual", "frigate-waves", 60.0),
        ("ppo-robust", "paper-random", 0.5),  # a frame stack
    ],
)
def test_compiled_decision_loop_equals_the_step_by_step_act(learner, scenario, horizon):
    """run_compiled (law, kernel and record compiled between decisions) gives act()'s episodes
    bit for bit; frigate-waves refills its noise every 256 steps, inside a 5-step decision."""
    from ship_course_env.rollout import rollout_batch

    seeds = [10_000, 10_001, 10_002]
    runs = []
    for compiled in (True, False):
        env = gym.make_vec("ShipCourse-v0", num_envs=3, scenario=scenario, horizon=horizon)
        agent = make_agent(learner, env)
        if not compiled:
            agent.run_compiled = None  # the rollout then calls act() once a step
        runs.append(rollout_batch(env, agent, seeds))
    for fast, slow in zip(*runs):
        assert fast.steps == slow.steps > 300
        np.testing.assert_array_equal(fast.action, slow.action)
        np.testing.assert_array_equal(fast.yaw_true, slow.yaw_true)
        assert fast.metrics()["return"] == slow.metrics()["return"]


def test_frame_stack_keeps_the_newest_frames_first_and_restarts_per_ship():
    from agents.residual import FrameStack

    stack = FrameStack(2, 3, width=2)
    first = stack.push(np.array([[1.0, 2.0], [5.0, 6.0]]))
    np.testing.assert_array_equal(first[0], [1, 2, 1, 2, 1, 2])  # a fresh ship: every slot
    stack.push(np.array([[3.0, 4.0], [7.0, 8.0]]))
    stack.restart(1)
    out = stack.push(np.array([[9.0, 9.5], [0.0, 0.5]]))
    np.testing.assert_array_equal(out[0], [9, 9.5, 3, 4, 1, 2])
    np.testing.assert_array_equal(out[1], [0, 0.5, 0, 0.5, 0, 0.5])
    only = stack.push(np.array([[-1.0, -1.0], [4.0, 4.0]]), rows=np.array([1]))
    np.testing.assert_array_equal(only[0], out[0])  # ship 0 untouched
    np.testing.assert_array_equal(only[1], [4, 4, 0, 0.5, 0, 0.5])


def test_stacked_training_observation_is_what_the_agent_decides_on():
    """With stack > 1 the training env and the agent build the same stacked features from the
    same episode (the agent's decisions replayed in the training env)."""
    from conftest import replay_residual_agent

    law = ResidualLaw(gamma=5.0, authority=50.0, hold=5, stack=3)
    seen, _, train_env, _ = replay_residual_agent("ppo-robust", law, 4, 0.3)
    assert seen[-1].shape == (1, law.obs_size) and not np.allclose(
        seen[-1][0, :14], seen[-1][0, 14:28]
    )
    train_env.close()
