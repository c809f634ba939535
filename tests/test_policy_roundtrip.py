"""A saved policy comes back as it was: format fields, normalization, metadata, error messages.

Written against the documented format (docs/security.md): ``STEM.json`` carries ``format``,
the algorithm, the scenario, the shapes and the observation statistics ``mean``, ``var``,
``clip_obs``, ``epsilon`` as numbers. The loaded agent must normalize exactly as SB3's
``VecNormalize`` does with those statistics, non-default clip and epsilon included.
"""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

import ship_course_env  # noqa: F401  (registers the env)
from agents.action_map import ActionMap
from agents.learned import PPOAgent, load_policy, normalize_obs, policy_path
from shipcourse.training.checkpoints import policy_metadata, save_policy

SCENARIO = "frigate-turns"


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """A tiny PPO policy with observation normalization (clip 3, epsilon 1e-3) saved to disk."""
    venv = DummyVecEnv([lambda: gym.make("ShipCourse-v0", scenario=SCENARIO)])
    vecnorm = VecNormalize(venv, norm_obs=True, norm_reward=False, clip_obs=3.0, epsilon=1e-3)
    vecnorm.reset()
    for _ in range(50):
        vecnorm.step(np.array([[0.5]], np.float32))
    model = PPO("MlpPolicy", vecnorm, n_steps=16, batch_size=16, seed=0, device="cpu")
    config = {"env_kwargs": {"scenario": "frigate-turns-random"}}
    meta = policy_metadata("ppo", SCENARIO, ActionMap(), config, seed=7)
    stem = tmp_path_factory.mktemp("policy") / "ppo-frigate-turns"
    save_policy(model, vecnorm, stem, meta)
    return {"stem": stem, "vecnorm": vecnorm, "model": model}


def test_metadata_carries_the_documented_fields(saved):
    meta = json.loads(saved["stem"].with_suffix(".json").read_text())
    assert meta["format"] == "shipcourse-policy/1"
    assert (meta["algo"], meta["scenario"], meta["seed"]) == ("ppo", SCENARIO, 7)
    assert meta["train_scenario"] == "frigate-turns-random"
    norm, rms = meta["normalization"], saved["vecnorm"].obs_rms
    np.testing.assert_array_equal(norm["mean"], rms.mean)
    np.testing.assert_array_equal(norm["var"], rms.var)
    assert (norm["clip_obs"], norm["epsilon"]) == (3.0, 1e-3)


def test_loaded_normalization_equals_vecnormalize(saved):
    """Observations beyond the clip on both sides: the agent's transform is VecNormalize's."""
    _policy, obs_rms, _map, _meta = load_policy(saved["stem"], "ppo")
    vecnorm = saved["vecnorm"]
    rms = vecnorm.obs_rms
    rng = np.random.default_rng(0)
    obs = (rms.mean + rng.normal(0, 10, size=(20, rms.mean.size)) * np.sqrt(rms.var)).astype(
        np.float32
    )
    want = vecnorm.normalize_obs(obs)
    assert want.max() == pytest.approx(3.0) and want.min() == pytest.approx(-3.0)
    got = np.array([normalize_obs(o, obs_rms, obs_rms.clip_obs, obs_rms.epsilon) for o in obs])
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-6)


def test_loaded_policy_acts_like_the_saved_model(saved):
    env = gym.make("ShipCourse-v0", scenario=SCENARIO)
    agent = PPOAgent(env.unwrapped, path=saved["stem"].with_suffix(".zip"))
    obs, info = env.reset(seed=0)
    agent.reset()
    vecnorm, model = saved["vecnorm"], saved["model"]
    for _ in range(5):
        got = agent.act(obs, info)
        want, _ = model.predict(vecnorm.normalize_obs(obs[None]), deterministic=True)
        np.testing.assert_allclose(got, np.clip(want[0], -1, 1), rtol=1e-5, atol=1e-6)
        obs, _, _, _, info = env.step(got)


def test_errors_name_the_field_and_the_choices(saved, tmp_path):
    env = gym.make("ShipCourse-v0", scenario="mariner-slowdown")
    # A models folder without the Mariner's policy (every family ships one in models/).
    for scenario in ("paper", "frigate-waves", "frigate-turns"):
        (tmp_path / f"ppo-{scenario}.zip").write_bytes(b"")
    with pytest.raises(
        FileNotFoundError, match=r"shipped for: frigate-turns, frigate-waves, paper"
    ):
        policy_path("ppo", env, directory=tmp_path)
    with pytest.raises(ValueError, match=r"(?<![A-Za-z])allow_off_scenario="):
        PPOAgent(
            gym.make("ShipCourse-v0", scenario=SCENARIO).unwrapped,
            path=saved["stem"].with_suffix(".zip"),
            allow_off_scenario="maybe",
        )


def test_shape_mismatch_names_both_files(saved, tmp_path):
    """Metadata that disagrees with the archive is refused, naming the archive and the JSON."""
    stem = tmp_path / "ppo-frigate-turns"
    stem.with_suffix(".zip").write_bytes(saved["stem"].with_suffix(".zip").read_bytes())
    meta = json.loads(saved["stem"].with_suffix(".json").read_text())
    meta["observation_shape"] = [9]
    stem.with_suffix(".json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match=r"policy .*ppo-frigate-turns\.zip: observation_shape"):
        load_policy(stem, "ppo")


def test_metadata_without_env_kwargs_trains_on_the_scenario():
    meta = policy_metadata("sac", "paper-random", ActionMap(), {}, seed=1)
    assert (meta["scenario"], meta["train_scenario"], meta["seed"]) == ("paper", "paper-random", 1)


def test_missing_policy_names_the_file_the_learner_and_the_training_command(tmp_path):
    env = gym.make("ShipCourse-v0", scenario="paper")
    with pytest.raises(FileNotFoundError) as err:
        policy_path("ppo_residual", env, tmp_path)
    message = str(err.value)
    assert "no shipped ppo-residual policy for scenario 'paper'" in message
    assert f"{tmp_path / 'ppo_residual-paper.zip'} does not exist" in message
    assert "--learner ppo-residual --scenario paper" in message


def test_models_dir_is_the_override_or_the_package_data(monkeypatch, tmp_path):
    from agents.learned import _models_dir

    monkeypatch.setenv("SHIPCOURSE_MODELS_DIR", str(tmp_path))
    assert _models_dir() == tmp_path
    monkeypatch.delenv("SHIPCOURSE_MODELS_DIR")
    shipped = _models_dir()
    assert shipped.name == "models" and any(shipped.glob("ppo-*.zip"))


class _RecordingModel:
    def predict(self, x, deterministic):
        self.seen = (x, deterministic)
        return np.array([0.25]), None


def test_decide_normalizes_with_vecnormalize_s_defaults():
    # The predict fallback (an architecture the array actor does not cover) on raw and on
    # normalized observations.
    from types import SimpleNamespace

    from agents.learned import LearnedAgent

    agent = LearnedAgent.__new__(LearnedAgent)
    agent.model, agent.actor, agent.obs_rms = _RecordingModel(), None, None
    obs = np.array([1.0, 2.00001, 5.0])
    assert agent.decide(obs) == np.array([0.25])
    assert agent.model.seen[0] is obs and agent.model.seen[1] is True
    # statistics without clip_obs / epsilon: VecNormalize's 10 and 1e-8 (var 0: eps decides)
    agent.obs_rms = SimpleNamespace(mean=np.array([1.0, 2.0, 1.0]), var=np.zeros(3))
    agent.decide(obs)
    np.testing.assert_allclose(agent.model.seen[0], [0.0, 1e-5 / 1e-4, 10.0], rtol=1e-5)
    assert agent.model.seen[1] is True


def test_non_default_network_comes_back(tmp_path):
    """The network is rebuilt from the saved ``policy_kwargs`` (here one hidden layer of 8 and a
    log std of -1.5), not from SB3's defaults: the loaded agent acts like the saved model."""
    venv = DummyVecEnv([lambda: gym.make("ShipCourse-v0", scenario=SCENARIO)])
    kwargs = {"net_arch": [8], "log_std_init": -1.5}
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=16, seed=1, device="cpu",
                policy_kwargs=kwargs)  # fmt: skip
    stem = tmp_path / "ppo-frigate-turns"
    save_policy(model, None, stem, policy_metadata("ppo", SCENARIO, ActionMap(), {}, seed=1))
    assert json.loads(stem.with_suffix(".json").read_text())["policy_kwargs"]["net_arch"] == [8]
    env = gym.make("ShipCourse-v0", scenario=SCENARIO)
    agent = PPOAgent(env.unwrapped, path=stem.with_suffix(".zip"))
    obs, info = env.reset(seed=0)
    agent.reset()
    for _ in range(5):
        got = agent.act(obs, info)
        want, _ = model.predict(obs[None], deterministic=True)
        np.testing.assert_allclose(got, np.clip(want[0], -1, 1), rtol=1e-5, atol=1e-6)
        obs, _, _, _, info = env.step(got)
