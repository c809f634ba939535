"""Learned agents: loading (shipped and path=...), acting on the standard env, clear errors."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from agents import list_agents, make_agent
from agents.learned import load_policy, policy_path, shipped_policies
from shipcourse.training import MODELS_DIR, ActionMap, LearnerAction, normalize_obs


def make(scenario: str = "paper", **kwargs) -> gym.Env:
    return gym.make("ShipCourse-v0", scenario=scenario, **kwargs)


def test_registered() -> None:
    assert {"ppo", "sac"} <= set(list_agents())


def test_path_policy_loads_and_acts_on_observation_only(tiny_paper_policy: Path) -> None:
    env = make(horizon=0.05)
    agent = make_agent("ppo", env, path=tiny_paper_policy)
    assert agent.uses_model is False
    assert agent.obs_rms is not None  # normalization statistics came with the policy
    obs, _ = env.reset(seed=3)
    agent.reset()
    steps = 0
    while True:
        action = agent.act(obs, {})  # no info: a learned agent must not need model quantities
        assert action.shape == (1,) and action.dtype == np.float32
        assert env.action_space.contains(action)
        obs, _, terminated, truncated, _ = env.step(action)
        steps += 1
        if terminated or truncated:
            break
    assert steps >= 1


def test_agent_applies_normalization_and_action_map(tiny_paper_policy: Path) -> None:
    env = make()
    agent = make_agent("ppo", env, path=tiny_paper_policy)
    model, obs_rms, action_map, _ = load_policy(tiny_paper_policy, "ppo")
    obs, _ = env.reset(seed=5)
    raw, _ = model.predict(normalize_obs(obs, obs_rms), deterministic=True)
    expected = ActionMap(mode="accel", scale=0.004).to_env(raw, obs, 0.001, 50.0)
    np.testing.assert_allclose(agent.act(obs, {}), expected, rtol=1e-6)
    assert action_map == ActionMap(mode="accel", scale=0.004)  # the paper block's map


@pytest.mark.parametrize(
    "amap",
    [
        ActionMap(power=3.0),
        ActionMap(scale=0.2),
        ActionMap(mode="rate", rate=20.0),
        ActionMap(mode="rate", rate=20.0, repeat=3),
        ActionMap(power=3.0, repeat=4),
    ],
    ids=["cubic", "scaled", "rate", "rate-hold3", "cubic-hold4"],
)
def test_action_map_matches_training_wrapper(amap: ActionMap) -> None:
    """The agent's translation reproduces, on the standard env, the env the learner trained on."""
    wrapped = LearnerAction(make(horizon=0.2), **dataclasses.asdict(amap))
    plain = make(horizon=0.2)
    dt, rudder_max = plain.unwrapped.dt, plain.unwrapped.scenario.rudder_max
    o1, _ = wrapped.reset(seed=1)
    o2, _ = plain.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(60):
        a = rng.uniform(-0.05, 0.05, size=1).astype(np.float32)
        o1, r1, t1, tr1, _ = wrapped.step(a)
        r2 = 0.0
        for _ in range(amap.repeat):  # what the agent does: hold a, re-apply the map
            o2, r, t2, tr2, _ = plain.step(amap.to_env(a, o2, dt, rudder_max))
            r2 += r
            if t2 or tr2:
                break
        np.testing.assert_array_equal(o1, o2)
        assert r1 == pytest.approx(r2, rel=1e-12) and (t1, tr1) == (t2, tr2)
        if t1 or tr1:
            break


@pytest.mark.parametrize("mode", ["angle", "rate"])
def test_action_map_on_a_batch_equals_row_by_row(mode: str) -> None:
    amap = ActionMap(mode=mode, power=3.0, rate=40.0)
    rng = np.random.default_rng(1)
    actions = rng.uniform(-1, 1, size=(5, 1))
    obs = rng.uniform(-1, 1, size=(5, 8)).astype(np.float32)
    batch = amap.to_env(actions, obs, 0.001, 50.0)
    assert batch.shape == (5, 1)
    for i in range(5):
        np.testing.assert_array_equal(batch[i], amap.to_env(actions[i], obs[i], 0.001, 50.0))


def test_rate_map_integrates_from_the_last_action() -> None:
    amap = ActionMap(mode="rate", rate=100.0)
    obs = np.zeros(8, np.float32)
    obs[7] = 0.5
    out = amap.to_env(np.array([1.0]), obs, dt=0.001, rudder_max=50.0)
    np.testing.assert_allclose(out, [0.5 + 100.0 * 0.001 / 50.0], rtol=1e-6)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("power", float("nan")),
        ("scale", 0.0),
        ("rate", float("inf")),
        ("repeat", 0),
        ("mode", "torque"),
    ],
)
def test_action_map_rejects_bad_values(field: str, value) -> None:
    with pytest.raises(ValueError, match=field):
        ActionMap(**{field: value})


def test_missing_file_names_the_path(tmp_path: Path) -> None:
    missing = tmp_path / "nothing.zip"
    with pytest.raises(FileNotFoundError, match=str(missing)):
        make_agent("sac", make(), path=missing)


def test_corrupt_model_file_names_the_path(tiny_paper_policy: Path, tmp_path: Path) -> None:
    for suffix in (".zip", ".json"):
        shutil.copy(tiny_paper_policy.with_name("best" + suffix), tmp_path / ("p" + suffix))
    bad = tmp_path / "p.zip"
    bad.write_bytes(b"this is not a zip archive")
    with pytest.raises(ValueError, match=str(bad)):
        make_agent("ppo", make(), path=bad)
    # A truncated archive (a copy killed mid-write) is caught too.
    bad.write_bytes(tiny_paper_policy.read_bytes()[:2000])
    with pytest.raises(ValueError, match=str(bad)):
        make_agent("ppo", make(), path=bad)


def test_corrupt_metadata_names_the_path(tiny_paper_policy: Path, tmp_path: Path) -> None:
    shutil.copy(tiny_paper_policy, tmp_path / "p.zip")
    (tmp_path / "p.json").write_text("{not json")
    with pytest.raises(ValueError, match=str(tmp_path / "p.json")):
        make_agent("ppo", make(), path=tmp_path / "p.zip")


def test_wrong_algorithm_is_rejected(tiny_paper_policy: Path) -> None:
    with pytest.raises(ValueError, match="not 'sac'"):
        make_agent("sac", make(), path=tiny_paper_policy)


def test_scenario_without_shipped_policy(tmp_path: Path) -> None:
    env = make("mariner-slowdown")
    with pytest.raises(FileNotFoundError, match="mariner-slowdown"):
        policy_path("ppo", env, directory=tmp_path)  # an empty models folder


REQUIRED = [(a, s) for a in ("ppo", "sac") for s in ("paper", "frigate-turns")]
SHIPPED = sorted(set(REQUIRED) | {(a, s) for a, scens in shipped_policies().items() for s in scens})


def test_policies_are_shipped_for_paper_and_a_real_ship() -> None:
    for algo in ("ppo", "sac"):
        have = shipped_policies().get(algo, [])
        assert "paper" in have and "frigate-turns" in have, (algo, have)


@pytest.mark.parametrize(("algo", "scenario"), SHIPPED)
def test_shipped_policy_loads_with_metadata(algo: str, scenario: str) -> None:
    path = MODELS_DIR / f"{algo}-{scenario}.zip"
    assert path.stat().st_size < 5_000_000  # small enough to commit
    meta = json.loads(path.with_suffix(".json").read_text())
    for key in (
        "algo",
        "scenario",
        "steps",
        "wall_time_s",
        "seed",
        "config",
        "versions",
        "git_commit",
        "eval",
    ):
        assert key in meta, key
    env = make(scenario + "-random")  # the randomized variant uses the base scenario's policy
    agent = make_agent(algo, env)
    # The base scenario's policy, not another one (what it does is pinned in test_pins.py).
    assert agent.path.name == f"{algo}-{scenario}.zip"
    obs, info = env.reset(seed=0)
    action = agent.act(obs, info)
    assert action.shape == (1,) and -1.0 <= float(action[0]) <= 1.0


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_a_loaded_policy_has_no_optimizer(algo: str) -> None:
    # Inference only: building torch's Adam would import torch._dynamo (seconds per process).
    from agents.policy_file import NoOptimizer

    policy, _, _, _ = load_policy(MODELS_DIR / f"{algo}-paper", algo)
    parts = [policy] if algo == "ppo" else [policy.actor, policy.critic]
    for part in parts:
        assert isinstance(part.optimizer, NoOptimizer)
        with pytest.raises(RuntimeError, match="built for inference"):
            part.optimizer.step()
