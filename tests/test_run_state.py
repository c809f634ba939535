"""The run state of a checkpoint (``shipcourse/training/run_state.py``): an env written mid-episode
and read back into a fresh env continues bit for bit; the file is pickle-free and refuses what
it does not know. The end-to-end check (a resumed ``train.py`` run equals an uninterrupted one)
is in tests/test_resume.py."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
from ship_course_env.vector_env import ShipCourseVectorEnv
from shipcourse.training import run_state as rs


def _through_file(state, tmp_path: Path):
    """``state`` written as the file's JSON plus arrays and read back."""
    arrays: dict[str, np.ndarray] = {}
    text = json.dumps(rs._split(state, arrays))
    np.savez(tmp_path / "s.npz", **arrays)
    with np.load(tmp_path / "s.npz", allow_pickle=False) as npz:
        return rs._join(json.loads(text), npz)


def _actions(n: int, shape: tuple[int, ...]) -> np.ndarray:
    return np.random.default_rng(5).uniform(-1, 1, (n, *shape)).astype(np.float32)


def test_a_single_env_continues_mid_episode(tmp_path):
    """frigate-waves-random: randomized parameters, waves, wind and sensor noise (its chunk of
    256 steps is refilled after the capture), an action delay; then a new episode."""
    kwargs = {"scenario": "frigate-waves-random", "horizon": 40.0, "action_delay": 0.3}
    a, b = (gym.make("ShipCourse-v0", **kwargs).unwrapped for _ in range(2))
    a.reset(seed=11)
    b.reset(seed=99)  # another episode: the restore must replace all of it
    acts = _actions(800, (1,))
    for u in acts[:137]:
        a.step(u)
    rs._restore_ship_env(b, _through_file(rs._ship_env_state(a), tmp_path))
    assert b.episode_scenario == a.episode_scenario
    ended = 0
    for u in acts[137:]:
        out_a, out_b = a.step(u), b.step(u)
        np.testing.assert_array_equal(out_a[0], out_b[0])
        assert out_a[1:] == out_b[1:]
        if out_a[2] or out_a[3]:
            ended += 1
            np.testing.assert_array_equal(a.reset()[0], b.reset()[0])
    assert ended >= 1  # the restored generator also draws the next episode


def test_the_vector_env_continues_mid_episode(tmp_path):
    """Three ships of frigate-waves-random (30 steps an episode): autoresets after the restore."""
    a, b = (ShipCourseVectorEnv(3, "frigate-waves-random", horizon=3.0) for _ in range(2))
    a.reset(seed=4)
    b.reset(seed=40)
    acts = _actions(200, (3, 1))
    for u in acts[:17]:
        a.step(u)
    rs._restore_vector_env(b, _through_file(rs._vector_env_state(a), tmp_path))
    for u in acts[17:]:
        out_a, out_b = a.step(u), b.step(u)
        for x, y in zip(out_a[:4], out_b[:4], strict=True):
            np.testing.assert_array_equal(x, y)
    assert b.episode_scenarios == a.episode_scenarios


def test_the_observation_history_continues_mid_episode(tmp_path):
    """A policy's observation history (its frames and fresh flags) is part of the run state:
    restored into an env stack that has seen other frames, the next observations are equal."""
    from shipcourse.training.env import make_vec_env

    def stack():
        return make_vec_env("paper-random", 2, 0, "native", {"horizon": 0.02},
                            {"mode": "jerk", "scale": 0.003}, history=3)  # fmt: skip

    a, b = stack(), stack()
    a.reset()
    b.reset()
    acts = _actions(40, (2, 1)) * 0.01
    for k in range(7):
        a.step(acts[k])
        b.step(acts[k + 20])
    chain_a, chain_b = rs._vec_chain(a), rs._vec_chain(b)
    states = [_through_file(rs._level_state(level), tmp_path) for level in chain_a]
    for level, state in zip(chain_b, states, strict=True):
        rs._restore_level(level, state)
    for k in range(7, 30):  # on through an episode end at 20 steps
        np.testing.assert_array_equal(a.step(acts[k])[0], b.step(acts[k])[0])


def test_scenarios_are_rebuilt_only_from_known_classes():
    scenario = gym.make("ShipCourse-v0", scenario="mariner-slowdown").unwrapped.scenario
    plain = json.loads(json.dumps(rs.scenario_to_plain(scenario)))
    assert rs.scenario_from_plain(plain) == scenario
    plain["phi0_schedule"]["__class__"] = "Popen"
    with pytest.raises(KeyError):
        rs.scenario_from_plain(plain)


def test_the_file_is_read_without_pickle(tmp_path):
    path = tmp_path / "last_run_state.npz"
    data = {"version": rs.VERSION, "meta": {}, "state": {"__array__": "a0"}}
    text = np.frombuffer(json.dumps(data).encode(), np.uint8)
    np.savez(path, __json__=text, a0=np.array([object()]))  # an array that only pickle reads
    with pytest.raises(ValueError, match="pickle"):
        rs.load(path)
    np.savez(path, __json__=np.frombuffer(json.dumps({"version": 0}).encode(), np.uint8))
    with pytest.raises(ValueError, match="version 0, expected 1"):
        rs.load(path)


def test_resume_restores_only_a_matching_state(tmp_path):
    """Another step count or other training envs (a curriculum stage): new episodes, and the
    model is left alone."""
    path = tmp_path / rs.FILE
    model = SimpleNamespace(num_timesteps=50)
    assert "no run state" in rs.resume(model, path, {"vec": "dummy"})
    meta = {"num_timesteps": 40, "env": {"vec": "dummy"}}
    data = {"version": rs.VERSION, "meta": meta, "state": {}}
    np.savez(path, __json__=np.frombuffer(json.dumps(data).encode(), np.uint8))
    assert "of step 40, not the model's" in rs.resume(model, path, {"vec": "dummy"})
    model.num_timesteps = 40
    assert "envs differ" in rs.resume(model, path, {"vec": "native"})
    assert vars(model) == {"num_timesteps": 40}


def test_restore_refuses_other_training_envs_naming_both():
    """A state restored into another env stack (a VecNormalize more or less) is a ValueError that
    names both stacks, before anything is changed."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    venv = DummyVecEnv([lambda: gym.make("ShipCourse-v0", scenario="frigate-turns")])
    model = SimpleNamespace(get_env=lambda: venv)
    state = {"classes": ["VecNormalize", "DummyVecEnv"]}
    with pytest.raises(ValueError, match=r"\['DummyVecEnv'\], the checkpoint's \['VecNormalize'"):
        rs.restore(model, state)
    assert vars(model).keys() == {"get_env"}
