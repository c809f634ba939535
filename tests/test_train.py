"""train.py: tiny runs of each algorithm, resume after an interruption, user errors, rl_zoo3."""

from __future__ import annotations

import importlib.util
import json
import re
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import pytest

from shipcourse import training as T

ROOT = Path(__file__).resolve().parent.parent
# train.py is a script at the repository root, not in a package: load it by path.
_spec = importlib.util.spec_from_file_location("train", ROOT / "train.py")
train = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(train)

# Tiny budgets: 20 steps of frigate at dt = 0.1 s per episode (horizon 2 s), so that the held-out
# evaluation (which uses the same --env task overrides) is quick too.
TINY = [
    "--scenario",
    "frigate-turns",
    "--env",
    "horizon=2",
    "--no-progress",
    "--eval-episodes",
    "2",
]
PPO_TINY = ["--algo", "ppo", *TINY, "--n-envs", "2", "--hp", "n_steps=64", "--hp", "batch_size=64"]
SAC_TINY = ["--algo", "sac", *TINY, "--hp", "learning_starts=50", "--hp", "batch_size=32"]


@pytest.fixture(scope="module")
def ppo_seed_3(tmp_path_factory) -> Path:
    """A tiny PPO run with seed 3 (its folder): the file checks and the same-seed run use it."""
    out = tmp_path_factory.mktemp("ppo-seed-3") / "run"
    assert train.main([*PPO_TINY, "--timesteps", "256", "--seed", "3", "--out", str(out)]) == 0
    return out


@pytest.mark.slow
@pytest.mark.parametrize("argv", [PPO_TINY, SAC_TINY], ids=["ppo", "sac"])
def test_tiny_run_writes_model_and_metadata(tmp_path: Path, request, argv: list[str]) -> None:
    if argv is PPO_TINY:
        out = request.getfixturevalue("ppo_seed_3")
    else:
        out = tmp_path / "run"
        assert train.main([*argv, "--timesteps", "256", "--out", str(out)]) == 0
    for name in ("best.zip", "best.json", "final.zip", "final.json", "metadata.json"):
        assert (out / name).is_file(), name
    assert (out / "checkpoints" / "state.json").is_file()
    assert any((out / "tb").iterdir()), "no TensorBoard log"
    meta = json.loads((out / "metadata.json").read_text())
    for key in (
        "algo",
        "scenario",
        "config",
        "seed",
        "steps",
        "wall_time_s",
        "versions",
        "git_commit",
        "final_eval",
        "action_map",
    ):
        assert key in meta, key
    assert meta["algo"] == argv[1] and meta["scenario"] == "frigate-turns"
    assert meta["steps"] >= 256
    assert meta["train_scenario"] == "frigate-turns-random"
    assert {"canonical/return", "random/return", "random/crashed"} <= set(meta["final_eval"])
    assert meta["versions"]["stable-baselines3"] != "not installed"
    if argv[1] == "sac":
        assert (out / "checkpoints" / "last_replay_buffer.pkl").is_file()


class Interrupt(Exception):
    """Stands in for a kill right after a checkpoint."""


@pytest.mark.slow
def test_resume_continues_the_step_count(tmp_path: Path, monkeypatch, capsys) -> None:
    out = tmp_path / "run"
    argv = [*SAC_TINY, "--timesteps", "300", "--checkpoint-every", "100", "--out", str(out)]
    real_save = T.ResumableCheckpoint.save

    def save_then_die(self: T.ResumableCheckpoint) -> None:
        real_save(self)
        raise Interrupt

    monkeypatch.setattr(T.ResumableCheckpoint, "save", save_then_die)
    with pytest.raises(Interrupt):
        train.main(argv)
    monkeypatch.setattr(T.ResumableCheckpoint, "save", real_save)
    state = json.loads((out / "checkpoints" / "state.json").read_text())
    done = state["num_timesteps"]
    assert 100 <= done < 300
    assert not (out / "metadata.json").exists()
    capsys.readouterr()

    assert train.main([*argv, "--resume"]) == 0
    assert f"resuming at step {done} of 300" in capsys.readouterr().out
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["steps"] == 300  # the same total, not 300 more
    # The replay buffer came back too: it holds the pre-interruption transitions.
    from stable_baselines3 import SAC

    model = SAC.load(out / "final.zip")
    model.load_replay_buffer(out / "checkpoints" / "last_replay_buffer.pkl")
    assert model.replay_buffer.size() == 300

    # A curriculum stage: resume with a larger total and other training overrides.
    stage = ["--timesteps", "400", "--hp", "env_kwargs={scenario: frigate-turns-random, speed: 7}"]
    assert train.main([*argv, "--resume", *stage]) == 0
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["steps"] == 400
    assert [s["to_step"] for s in meta["stages"]] == [300, 300, 400]
    assert meta["stages"][-1]["env_kwargs"] == {"speed": 7, "horizon": 2}

    # Resuming a run that is already at its total finishes it (final policy and metadata)
    # instead of failing on callbacks that learn() never bound.
    (out / "metadata.json").unlink()
    assert train.main([*argv, "--resume", *stage]) == 0
    assert json.loads((out / "metadata.json").read_text())["steps"] == 400


@pytest.mark.slow
def test_native_vector_env_run(tmp_path: Path) -> None:
    """--vec native trains through the batched env, with the config's action map applied."""
    out = tmp_path / "run"
    argv = [*PPO_TINY, "--vec", "native", "--n-envs", "4", "--timesteps", "256", "--out", str(out)]
    argv[argv.index("--scenario") + 1] = "paper"
    argv[argv.index("horizon=2")] = "horizon=0.05"
    assert train.main(argv) == 0
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["steps"] >= 256 and meta["action_map"]["mode"] == "accel"  # the paper block's map


def test_resume_without_checkpoint_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="no checkpoint"):
        train.main([*SAC_TINY, "--timesteps", "100", "--out", str(tmp_path / "none"), "--resume"])


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--algo", "dqn", "--scenario", "paper"], "unknown algorithm 'dqn'"),
        (["--algo", "ppo", "--scenario", "atlantis"], "unknown scenario 'atlantis'"),
        (["--algo", "ppo", "--scenario", "paper", "--vec", "threads"], "unknown vector env"),
        (["--algo", "ppo", "--scenario", "paper", "--timesteps", "0"], "--timesteps: '0'"),
        (["--algo", "ppo", "--scenario", "paper", "--env", "dt=-1"], "dt=-1"),
        (["--algo", "ppo", "--scenario", "paper", "--config", "/nonexistent.yml"], "cannot read"),
        (["--algo", "ppo", "--scenario", "paper", "--env", "horizon"], "expected KEY=VALUE"),
    ],
)
def test_user_errors_are_one_line_and_exit_2(tmp_path: Path, capsys, args, message) -> None:
    assert train.run([*args, "--out", str(tmp_path / "out")]) == 2
    assert message in capsys.readouterr().err


def test_user_error_names_the_valid_values_without_traceback(tmp_path: Path, capsys) -> None:
    # In-process: the real script's exit status and the absence of a traceback are checked in a
    # fresh interpreter by test_bad_input.py and test_cli_errors.py.
    assert train.run(["--algo", "ppo", "--scenario", "atlantis", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "unknown scenario 'atlantis'" in err and "paper-random" in err
    assert "Traceback" not in err


def test_unwritable_out_dir(tmp_path: Path) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    with pytest.raises(ValueError, match=re.escape(str(blocker))):
        train.main(["--algo", "ppo", "--scenario", "paper", "--out", str(blocker / "sub")])


def test_help_explains_every_option(capsys) -> None:
    assert train.run(["--help"]) == 0
    out = capsys.readouterr().out
    for opt in (
        "--algo",
        "--scenario",
        "--timesteps",
        "--seed",
        "--n-envs",
        "--config",
        "--out",
        "--resume",
        "--vec",
    ):
        assert opt in out


def test_config_blocks(tmp_path: Path) -> None:
    paper = T.load_config("ppo", "paper-random")
    assert paper["_block"] == "paper" and paper["env_kwargs"]["scenario"] == "paper-random"
    # Every scenario family has its own block now; the random variant finds its family's.
    assert T.load_config("sac", "mariner-slowdown-random")["_block"] == "mariner-slowdown"
    only_default = tmp_path / "sac.yml"  # a scenario without a block falls back to default
    only_default.write_text("default:\n  gamma: 0.9\n")
    assert T.load_config("sac", "mariner-slowdown", path=only_default)["_block"] == "default"
    assert T.wrapper_kwargs(paper)["mode"] == "accel"  # the paper block's yaw-acceleration map


@pytest.mark.slow
def test_rl_zoo_smoke(tmp_path: Path) -> None:
    """The RL Zoo trains with our config file (its paper block: ShipCourse-v0 is the paper case)."""
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "rl_zoo3.train",
            "--algo",
            "sac",
            "--env",
            "ShipCourse-v0",
            "--gym-packages",
            "ship_course_env",
            "-conf",
            str(ROOT / "configs" / "sac.yml"),
            "-n",
            "200",
            "-f",
            str(tmp_path),
            "--eval-freq",
            "-1",
            "--env-kwargs",
            "horizon:0.1",
            "-params",
            "learning_starts:50",
            "batch_size:32",
            "--seed",
            "0",
            "--verbose",
            "0",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert list(tmp_path.glob("sac/ShipCourse-v0_*/ShipCourse-v0.zip"))


@pytest.mark.slow
def test_same_seed_same_policy(tmp_path: Path, ppo_seed_3: Path) -> None:
    """On one machine with one torch thread, a seed fixes the whole run (see the README for how far
    this carries across machines and through --resume)."""
    from stable_baselines3 import PPO

    out = tmp_path / "again"
    assert train.main([*PPO_TINY, "--timesteps", "256", "--seed", "3", "--out", str(out)]) == 0
    params = [PPO.load(run / "final.zip").policy.state_dict() for run in (ppo_seed_3, out)]
    assert all((params[0][k] == params[1][k]).all() for k in params[0])


def test_selection_ranks_any_crash_below_every_crash_free_checkpoint() -> None:
    """The held-out score: mean return of the randomized, perturbed and corner episodes, and a
    crash in any of them outranks any return difference (fewer crashes above more)."""
    from shipcourse.training.evaluation import eval_score

    def metrics(ret: float, crashed: float) -> dict[str, float]:
        return {
            "canonical/return": 1e6,  # never part of the score
            "canonical/crashed": 1.0,
            "random/return": ret,
            "random/crashed": crashed,
            "perturbed/return": ret,
            "perturbed/crashed": 0.0,
        }

    assert eval_score(metrics(20_000.0, 0.0)) == 20_000.0
    crash_free_low, crashed_high = eval_score(metrics(100.0, 0.0)), eval_score(metrics(4e4, 0.5))
    assert crashed_high < crash_free_low
    assert eval_score(metrics(100.0, 1.0)) < crashed_high
    assert eval_score({"canonical/return": 5.0, "canonical/crashed": 1.0}) < 5.0 - 1e8
    corner = {**metrics(20_000.0, 0.0), "singular/return": 17_000.0, "singular/crashed": 1 / 3}
    assert eval_score(corner) == pytest.approx(19_000.0 - 1e9 / 9)  # a corner crash counts


def test_selection_covers_phi0s_near_singular_corner() -> None:
    """Where phi0's offset is randomized, the selection adds episodes with it at the low end of
    its range (the deepest dips), on seeds of their own; elsewhere nothing is added."""
    from ship_course_env.scenarios import singular_corner
    from shipcourse.training.evaluation import HELD_OUT_SEED

    assert singular_corner("paper-random") == {"phi0_offset": 1.01}
    assert singular_corner("frigate-turns-random") == {}
    assert singular_corner("mariner-slowdown-random") == {}
    env = gym.make("ShipCourse-v0", scenario="paper-random", **singular_corner("paper-random"))
    env.reset(seed=HELD_OUT_SEED + 7)
    drawn = env.unwrapped.episode_scenario
    assert drawn.phi0_schedule.offset == 1.01 and drawn.ref_amplitude_scale != 1.0
