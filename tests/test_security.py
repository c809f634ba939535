"""Policy files cannot run code: payloads are refused by name and nothing of them runs.

Every payload here is harmless: unpickling it creates an empty marker file in the test's own
temporary folder (``builtins.open(marker, "w")``). Each test first shows that the payload is
live (plain ``pickle.loads`` creates the marker), then that loading the policy refuses the file
with a ``ValueError`` naming it and the marker does not appear.
"""

from __future__ import annotations

import base64
import json
import pickle
import re
import shutil
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import ship_course_env  # noqa: F401  (registers the env)
from agents import make_agent
from agents.learned import MODELS_DIR, load_policy
from agents.policy_file import FORMAT, pickle_globals, unsafe_globals
from shipcourse.training.convert_policies import convert_policy, read_vecnormalize_pickle


class Marker:
    """Unpickles into ``open(path, "w")`` (pickled as ``io.open``): creates an empty file."""

    def __init__(self, path: Path) -> None:
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def payload(marker: Path) -> bytes:
    return pickle.dumps(Marker(marker))


def assert_live(raw: bytes, marker: Path) -> None:
    """The control: the payload really runs when unpickled (then the marker is removed)."""
    pickle.loads(raw).close()
    assert marker.exists()
    marker.unlink()


def copy_shipped(tmp_path: Path, name: str = "ppo-paper") -> Path:
    for suffix in (".zip", ".json"):
        shutil.copy(MODELS_DIR / f"{name}{suffix}", tmp_path / f"{name}{suffix}")
    return tmp_path / f"{name}.zip"


def paper_env() -> gym.Env:
    return gym.make("ShipCourse-v0", scenario="paper")


def test_pkl_next_to_a_policy_is_refused_and_not_run(tmp_path: Path) -> None:
    policy = copy_shipped(tmp_path)
    marker = tmp_path / "pkl-ran"
    pkl = tmp_path / "ppo-paper.vecnormalize.pkl"
    pkl.write_bytes(payload(marker))
    assert_live(pkl.read_bytes(), marker)
    with pytest.raises(ValueError, match=r"refusing .*ppo-paper\.vecnormalize\.pkl") as err:
        make_agent("ppo", paper_env(), path=policy)
    assert str(pkl) in str(err.value)
    assert not marker.exists()


def test_pkl_in_the_models_folder_is_refused_by_the_default_lookup(tmp_path, monkeypatch):
    """A payload dropped into the shipped folder stops ``make_agent("ppo", env)`` too."""
    import agents.learned as learned

    copy_shipped(tmp_path)
    marker = tmp_path / "models-ran"
    (tmp_path / "ppo-paper.vecnormalize.pkl").write_bytes(payload(marker))
    monkeypatch.setattr(learned, "policy_path", lambda algo, env: tmp_path / f"{algo}-paper.zip")
    with pytest.raises(ValueError, match=r"vecnormalize\.pkl"):
        make_agent("ppo", paper_env())
    assert not marker.exists()


@pytest.mark.parametrize("entry", ["observation_space", "lr_schedule", "policy_class"])
def test_serialized_payload_in_the_zip_data_is_refused_and_not_run(tmp_path, entry) -> None:
    policy = copy_shipped(tmp_path)
    marker = tmp_path / "zip-ran"
    raw = payload(marker)
    assert_live(raw, marker)
    evil = tmp_path / "evil.zip"
    with zipfile.ZipFile(policy) as zin, zipfile.ZipFile(evil, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "data":
                doc = json.loads(data)
                doc[entry] = {
                    ":type:": "<class 'x'>",
                    ":serialized:": base64.b64encode(raw).decode(),
                }
                data = json.dumps(doc).encode()
            zout.writestr(item, data)
    shutil.copy(tmp_path / "ppo-paper.json", tmp_path / "evil.json")
    with pytest.raises(ValueError, match=re.escape(f"refusing learned policy file {evil}")) as err:
        make_agent("ppo", paper_env(), path=evil)
    assert repr(entry) in str(err.value) and "io.open" in str(err.value)
    assert not marker.exists()


def test_weights_file_with_a_payload_is_refused(tmp_path: Path) -> None:
    """``policy.pth`` is read with ``torch.load(weights_only=True)``: a pickle payload is refused."""
    import torch

    policy = copy_shipped(tmp_path)
    marker = tmp_path / "pth-ran"
    evil = tmp_path / "evil.zip"
    with zipfile.ZipFile(policy) as zin, zipfile.ZipFile(evil, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "policy.pth":
                path = tmp_path / "payload.pth"
                torch.save({"w": Marker(marker)}, path)
                data = path.read_bytes()
            zout.writestr(item, data)
    shutil.copy(tmp_path / "ppo-paper.json", tmp_path / "evil.json")
    with pytest.raises(
        ValueError, match=re.escape(f"refusing learned policy file {evil}: policy.pth")
    ):
        make_agent("ppo", paper_env(), path=evil)
    assert not marker.exists()


def test_static_scan_reads_every_pickle_protocol_without_running_it(tmp_path: Path) -> None:
    marker = tmp_path / "scan-ran"
    for protocol in range(pickle.HIGHEST_PROTOCOL + 1):
        raw = pickle.dumps(Marker(marker), protocol=protocol)
        assert unsafe_globals(raw) in (["io.open"], ["builtins.open"]), protocol
    assert not marker.exists()
    # Plain data passes; numpy arrays reference numpy only.
    assert unsafe_globals(pickle.dumps({"a": [1, 2.0, "x"]})) == []
    assert list(pickle_globals(pickle.dumps(np.zeros(3)))) != []
    assert unsafe_globals(pickle.dumps(np.zeros(3))) == []
    # A name built at unpickling time cannot be read statically: refused as "?".
    assert unsafe_globals(b"\x80\x04\x8c\x02os\x94\x8c\x06system\x94\x85\x93.") != []


def test_shipped_policies_are_pickle_free_and_load(tmp_path: Path) -> None:
    assert not list(MODELS_DIR.glob("*.pkl"))
    zips = sorted(MODELS_DIR.glob("*.zip"))
    assert zips
    for path in zips:
        meta = json.loads(path.with_suffix(".json").read_text())
        assert meta["format"] == FORMAT, path
        assert meta["normalization"] is None or isinstance(meta["normalization"], dict)
        policy, _, _, _ = load_policy(path, meta["algo"])
        obs = np.zeros(meta["observation_shape"], np.float32)
        action, _ = policy.predict(obs, deterministic=True)
        assert action.shape == (1,) and np.all(np.isfinite(action))


def test_loaded_policy_acts_like_the_sb3_model(tmp_path: Path) -> None:
    """The network rebuilt from plain data gives SB3's own deterministic actions (trusted copy)."""
    from stable_baselines3 import PPO

    path = MODELS_DIR / "ppo-paper.zip"
    policy, _, _, _ = load_policy(path, "ppo")
    reference = PPO.load(str(path), device="cpu")  # unpickles: only for our own shipped file
    width = policy.observation_space.shape[0]  # 8 x the policy's observation history
    x = np.random.default_rng(0).uniform(-3, 3, (20, width)).astype(np.float32)
    for obs in x:
        np.testing.assert_array_equal(
            policy.predict(obs, deterministic=True)[0],
            reference.predict(obs, deterministic=True)[0],
        )


def _old_format_policy(tmp_path: Path, norm_obs: bool) -> Path:
    """A policy in the old format: SB3 zip, JSON naming a VecNormalize pickle, the pickle."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    venv = VecNormalize(DummyVecEnv([lambda: gym.make("ShipCourse-v0", horizon=0.01)]),
                        norm_obs=norm_obs)  # fmt: skip
    venv.reset()
    for _ in range(5):
        venv.step(np.zeros((1, 1), np.float32))
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=16, policy_kwargs={"net_arch": [4]})
    stem = tmp_path / "old"
    model.save(str(stem) + ".zip")
    venv.save(str(stem) + ".vecnormalize.pkl")
    meta = {"algo": "ppo", "scenario": "paper", "action_map": {}, "normalization": "x.pkl"}
    (tmp_path / "old.json").write_text(json.dumps(meta))
    return stem.with_suffix(".zip")


def test_converter_moves_the_statistics_into_json_and_deletes_the_pickle(tmp_path: Path):
    policy = _old_format_policy(tmp_path, norm_obs=True)
    pkl = tmp_path / "old.vecnormalize.pkl"
    with pytest.raises(ValueError, match=r"old\.vecnormalize\.pkl"):
        load_policy(policy, "ppo")  # the old format is refused until converted
    expected = pickle.loads(pkl.read_bytes()).obs_rms  # trusted: the test made it
    convert_policy(policy)
    assert not pkl.exists()
    _, norm, _, meta = load_policy(policy, "ppo", paper_env())
    assert meta["format"] == FORMAT and meta["observation_shape"] == [8]
    np.testing.assert_array_equal(norm.mean, expected.mean)
    np.testing.assert_array_equal(norm.var, expected.var)


def test_converter_refuses_a_payload_pickle(tmp_path: Path) -> None:
    policy = _old_format_policy(tmp_path, norm_obs=False)
    pkl = tmp_path / "old.vecnormalize.pkl"
    assert read_vecnormalize_pickle(pkl) is None  # the real one: norm_obs off, no statistics
    marker = tmp_path / "convert-ran"
    pkl.write_bytes(payload(marker))
    with pytest.raises(ValueError, match=re.escape(f"refusing {pkl}")):
        convert_policy(policy)
    assert not marker.exists() and pkl.exists()


@pytest.mark.slow
def test_evaluate_with_a_payload_in_the_models_folder_fails_and_runs_nothing(tmp_path):
    """The old result: a normal run, exit 0, payload executed. Now: the ppo rows fail with the
    refusal, the exit code says so, and the marker never appears."""
    import os
    import subprocess
    import sys

    models = tmp_path / "models"
    models.mkdir()
    copy_shipped(models)
    marker = tmp_path / "evaluate-ran"
    (models / "ppo-paper.vecnormalize.pkl").write_bytes(payload(marker))
    root = Path(__file__).resolve().parent.parent
    env = {**os.environ, "PYTHONPATH": str(root), "SHIPCOURSE_MODELS_DIR": str(models)}
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, str(root / "evaluate.py"), "--agents", "ppo", "zg", "--scenarios",
         "paper", "--horizon", "0.1", "--seeds", "1", "--workers", "0", "--no-figures",
         "--no-progress", "--no-robustness", "--out", str(out)],
        capture_output=True, text=True, env=env, timeout=600,
    )  # fmt: skip
    assert proc.returncode == 1, proc.stderr
    assert not marker.exists()
    doc = json.loads((out / "results.json").read_text())
    assert {e["agent"] for e in doc["episodes"]} == {"zg"}
    assert doc["failed"] and all("vecnormalize.pkl" in f["reason"] for f in doc["failed"])


# ---- metadata checked against the env --------------------------------------------------------
def test_policy_of_another_scenario_is_refused_unless_asked_for(tmp_path: Path) -> None:
    path = MODELS_DIR / "ppo-paper.zip"
    env = gym.make("ShipCourse-v0", scenario="frigate-turns")
    with pytest.raises(ValueError) as err:
        make_agent("ppo", env, path=path)
    message = str(err.value)
    assert "ppo-paper.json" in message and "'paper'" in message and "'frigate-turns'" in message
    agent = make_agent("ppo:allow_off_scenario=true", env, path=path)
    assert agent.metadata["off_scenario"] == {"policy": "paper", "env": "frigate-turns"}
    assert agent.spec == "ppo:allow_off_scenario=true"  # the results' row name records it
    with pytest.raises(ValueError, match="allow_off_scenario='maybe'"):
        make_agent("ppo:allow_off_scenario=maybe", env, path=path)


def _edited_copy(tmp_path: Path, edit) -> Path:
    policy = copy_shipped(tmp_path)
    meta_path = tmp_path / "ppo-paper.json"
    meta = json.loads(meta_path.read_text())
    edit(meta)
    meta_path.write_text(json.dumps(meta))
    return policy


@pytest.mark.parametrize(
    ("edit", "words"),
    [
        (lambda m: m["action_map"].update(mode="rate"), ["action_map", "training config"]),
        (lambda m: m["action_map"].update(power=2.0), ["action_map", "power=1.0"]),
        (lambda m: m.update(observation_shape=[9]), ["observation_shape (9,)", "in the archive"]),
        (lambda m: m.update(action_shape=[2]), ["action_shape (2,)", "(1,)"]),
        (lambda m: m.update(env_action_mode="rate"), ["action_mode='rate'", "'angle'"]),
        (lambda m: m.update(normalization="best.vecnormalize.pkl"), ["pickle", "convert"]),
        (lambda m: m.update(policy_kwargs={"net_arch": [32]}), ["weights do not fit"]),
        (lambda m: m.update(policy_kwargs={"activation_fn": "os.system"}), ["activation_fn"]),
    ],
    ids=["mode", "power", "obs", "act", "env-mode", "norm-pkl", "net", "activation"],
)
def test_edited_metadata_is_refused_naming_the_file(tmp_path: Path, edit, words) -> None:
    policy = _edited_copy(tmp_path, edit)
    with pytest.raises(ValueError) as err:
        make_agent("ppo", paper_env(), path=policy)
    message = str(err.value)
    assert "ppo-paper" in message, message
    for word in words:
        assert word in message, (word, message)


def test_config_with_an_eval_payload_is_refused_and_not_run(tmp_path: Path, capsys) -> None:
    """RL Zoo's string form of policy_kwargs is parsed, not evaluated."""
    from shipcourse.training.cli import run

    marker = tmp_path / "config-ran"
    config = tmp_path / "evil.yml"
    config.write_text(
        "default:\n  n_timesteps: 64\n  n_envs: 1\n  n_steps: 32\n  batch_size: 32\n"
        f"  policy_kwargs: \"open('{marker}', 'w') or dict()\"\n"
    )
    argv = ["--algo", "ppo", "--scenario", "paper", "--config", str(config), "--no-progress"]
    assert run([*argv, "--out", str(tmp_path / "run")]) == 2
    assert "policy_kwargs" in capsys.readouterr().err
    assert not marker.exists()
