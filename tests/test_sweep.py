"""train.py sweeps and searches on local Ray at tiny budgets: the summary, the resume rule, Tune."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest
import yaml
from conftest import skip_module_without

from shipcourse.training import cli, options, plan, sweep
from shipcourse.training.callbacks import ResumableCheckpoint
from shipcourse.training.config import load_config
from shipcourse.training.evaluation import eval_score

# Skipped without Ray, checked without importing it (the imports above need no Ray).
skip_module_without("ray", "optuna")

ROOT = Path(__file__).resolve().parent.parent
# 2 s episodes (20 steps at dt = 0.1 s) so that each held-out evaluation is quick as well.
TINY = ["--scenarios", "frigate-turns", "--env", "horizon=2", "--eval-episodes", "1"]
PPO = ["--algos", "ppo", *TINY, "--n-envs", "2", "--hp", "n_steps=64", "--hp", "batch_size=64"]
SAC = ["--algos", "sac", *TINY, "--hp", "learning_starts=50", "--hp", "batch_size=32"]


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f))


@pytest.mark.slow
@pytest.mark.ray
@pytest.mark.usefixtures("ray_local")
def test_two_run_sweep_writes_run_folders_and_summary(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    argv = [*PPO, "--seeds", "0-1", "--timesteps", "256", "--out", str(out), "--no-progress"]
    assert cli.main(argv) == 0
    doc = json.loads((out / "sweep.json").read_text())
    assert doc["meta"]["complete"] and doc["meta"]["runs_planned"] == 2
    assert doc["meta"]["ray_address"] == "local" and doc["meta"]["ray_cpus"] >= 1
    runs = doc["runs"]
    assert [(r["algo"], r["scenario"], r["seed"], r["status"]) for r in runs] == [
        ("ppo", "frigate-turns", 0, "trained"),
        ("ppo", "frigate-turns", 1, "trained"),
    ]
    for row in runs:
        run_dir = out / row["dir"]
        meta = json.loads((run_dir / "metadata.json").read_text())
        assert meta["seed"] == row["seed"] and row["steps"] == meta["steps"] >= 256
        assert row["final_score"] == pytest.approx(eval_score(meta["final_eval"]))
        assert row["best_score"] == pytest.approx(meta["best_score"])
        assert row["best_score"] >= row["final_score"] - 1e-9  # the final eval is a candidate too
        assert "done: " in (run_dir / "train.log").read_text()  # the run's output, not the driver's
    (group,) = doc["summary"]
    finals = [r["final_score"] for r in runs]
    assert (group["algo"], group["scenario"], group["runs"], group["final_score_n"]) == (
        "ppo",
        "frigate-turns",
        2,
        2,
    )
    assert group["final_score_mean"] == pytest.approx(sum(finals) / 2)
    assert group["final_score_std"] == pytest.approx(abs(finals[0] - finals[1]) / math.sqrt(2))
    assert group["best_score_max"] == pytest.approx(max(r["best_score"] for r in runs))
    # The CSV files hold the same numbers.
    rows = read_csv(out / "sweep_runs.csv")
    assert [float(r["final_score"]) for r in rows] == pytest.approx(finals)
    (summary,) = read_csv(out / "sweep_summary.csv")
    assert float(summary["final_score_mean"]) == pytest.approx(group["final_score_mean"])


class Interrupt(Exception):
    """Stands in for a kill right after a checkpoint."""


@pytest.mark.slow
@pytest.mark.ray
@pytest.mark.usefixtures("ray_local")
def test_rerun_skips_finished_runs_and_resumes_interrupted_ones(
    tmp_path: Path, monkeypatch
) -> None:
    out = tmp_path / "sweep"
    common = [*SAC, "--timesteps", "300", "--checkpoint-every", "100", "--out", str(out)]
    args = options.build_parser(sweep=True).parse_args([*common, "--seeds", "0", "1"])
    runs, _ = plan.sweep_runs(args, sweep.DEFAULT_OUT)
    finished, interrupted, untouched = (
        *runs,
        plan.Run("sac", "frigate-turns", 2, out / "sac-frigate-turns-s2"),
    )
    # Seed 0 runs to the end; seed 1 dies right after its first checkpoint.
    single = ["--algo", "sac", "--scenario", "frigate-turns", "--env", "horizon=2",
              "--eval-episodes", "1", "--hp", "learning_starts=50", "--hp", "batch_size=32",
              "--timesteps", "300", "--checkpoint-every", "100", "--no-progress"]  # fmt: skip
    assert cli.main([*single, "--seed", "0", "--out", str(finished.dir)]) == 0
    real_save = ResumableCheckpoint.save

    def save_then_die(self: ResumableCheckpoint) -> None:
        real_save(self)
        raise Interrupt

    monkeypatch.setattr(ResumableCheckpoint, "save", save_then_die)
    with pytest.raises(Interrupt):
        cli.main([*single, "--seed", "1", "--out", str(interrupted.dir)])
    monkeypatch.setattr(ResumableCheckpoint, "save", real_save)
    done = json.loads((interrupted.dir / "checkpoints" / "state.json").read_text())["num_timesteps"]
    assert 100 <= done < 300 and not (interrupted.dir / "metadata.json").exists()
    assert [sweep.run_status(r, 300) for r in (finished, interrupted, untouched)] == [
        "finished",
        "interrupted",
        "new",
    ]
    # A larger budget makes a finished run an interrupted one (it is extended, not redone).
    assert sweep.run_status(finished, 400) == "interrupted"
    finished_meta = (finished.dir / "metadata.json").read_bytes()

    assert cli.main([*common, "--seeds", "0-1", "--no-progress"]) == 0
    runs = json.loads((out / "sweep.json").read_text())["runs"]
    assert [(r["seed"], r["status"], r["steps"]) for r in runs] == [
        (0, "skipped", 300),
        (1, "resumed", 300),
    ]
    assert (finished.dir / "metadata.json").read_bytes() == finished_meta  # not trained again
    assert not (finished.dir / "train.log").exists()
    assert f"resuming at step {done} of 300" in (interrupted.dir / "train.log").read_text()
    meta = json.loads((interrupted.dir / "metadata.json").read_text())
    assert [s["from_step"] for s in meta["stages"]] == [0, done]


@pytest.mark.slow
@pytest.mark.ray
@pytest.mark.usefixtures("ray_local")
def test_two_trial_tune_search_writes_a_block_train_reads_back(tmp_path: Path) -> None:
    out = tmp_path / "tune"
    config = ROOT / "configs" / "ppo.yml"
    # Rollouts of 2 x 32 = 64 steps: PPO evaluates between whole rollouts, every 64 steps here.
    rollout = ["--hp", "n_steps=32", "--hp", "batch_size=32"]
    argv = [
        *PPO,
        *rollout,
        "--tune",
        "2",
        "--seeds",
        "0",
        "--timesteps",
        "256",
        "--eval-every",
        "64",
    ]
    assert cli.main([*argv, "--config", str(config), "--out", str(out), "--no-progress"]) == 0
    space = yaml.safe_load(config.read_text())["search_space"]
    trials = read_csv(out / "trials.csv")
    assert len(trials) == 2 and not any(t["error"] for t in trials)
    for trial in trials:
        for key, spec in space.items():
            (kind, values), value = next(iter(spec.items())), yaml.safe_load(trial[f"config/{key}"])
            if kind == "choice":
                assert value in values
            else:
                assert values[0] <= value <= values[1]
    # Every held-out evaluation reached Tune (what ASHA decides on), not only the last one: at
    # 64, 128 and 192 steps and the final one at 256, or up to 128 or 192 for a trial ASHA stopped.
    reports = {}
    for path in (out / "tune").glob("trial_*/progress.csv"):
        rows = read_csv(path)
        reports[rows[0]["trial_id"]] = [float(r["timesteps"]) for r in rows]
    assert set(reports) == {t["trial"] for t in trials}
    for trial in trials:
        steps = reports[trial["trial"]]
        stopped = trial["stopped_early"] == "True"
        assert steps == [64.0, 128.0, 192.0, 256.0][: len(steps)] and len(steps) >= 2, steps
        assert (steps[-1] < 256) == stopped, (trial, steps)

    # The best is picked among the trials that reached the largest budget (equal budgets).
    furthest = max(min(float(t["timesteps"]), 256.0) for t in trials)
    compared = [t for t in trials if t["compared_at_budget"] == "True"]
    assert compared and all(min(float(t["timesteps"]), 256.0) == furthest for t in compared)
    best_trial = max(compared, key=lambda t: float(t["score"]))
    assert "compared at equal budgets" in (out / "best.yml").read_text()
    best = load_config("ppo", "frigate-turns", out / "best.yml")
    for key in space:
        assert best[key] == yaml.safe_load(best_trial[f"config/{key}"]), key
    base = load_config("ppo", "frigate-turns", config)
    assert {k: v for k, v in best.items() if k not in space and k != "_block"} == {
        k: v for k, v in base.items() if k not in space and k != "_block"
    }
    blocks = yaml.safe_load((out / "best.yml").read_text())
    assert blocks["ShipCourse-frigate-turns-v0"] == blocks["frigate-turns"]  # RL Zoo reads it too
    run = tmp_path / "again"
    single = ["--algo", "ppo", "--scenario", "frigate-turns", "--env", "horizon=2", "--no-progress"]
    assert cli.main([*single, "--timesteps", "64", "--n-envs", "2", "--hp", "n_steps=32", "--hp", "batch_size=64",
                     "--config", str(out / "best.yml"), "--out", str(run)]) == 0  # fmt: skip
    used = json.loads((run / "metadata.json").read_text())["config"]
    assert used["learning_rate"] == best["learning_rate"] and used["_block"] == "frigate-turns"


def test_tune_compares_trials_at_equal_budgets():
    """ASHA stopped trial 0 at 2,048 steps (score 813); trial 1 ran to 4,096 (its score there 800,
    its best 843): the scores at different budgets are not compared, trial 1 wins."""
    from shipcourse.training.tune import equal_budget_best

    stopped = [(1024, 700.0), (2048, 813.0)]
    full = [(1024, 720.0), (2048, 830.0), (3072, 843.0), (4096, 800.0)]
    assert equal_budget_best([stopped, full], 4096) == (1, 4096, [1])
    # Two at the full budget (rollouts overshoot it: 4,160 counts as 4,096): the better there.
    other = [(1024, 650.0), (2048, 790.0), (4160, 805.0)]
    assert equal_budget_best([stopped, full, other], 4096) == (2, 4096, [1, 2])
    # A failed trial (no reports) never wins; none reporting is an error.
    assert equal_budget_best([[], stopped], 4096) == (1, 2048, [1])
    with pytest.raises(ValueError, match="no trial"):
        equal_budget_best([[], []], 4096)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--algos", "dqn", "--scenarios", "paper"], "unknown algorithm 'dqn'"),
        (["--algos", "ppo", "--scenarios", "atlantis"], "unknown scenario 'atlantis'"),
        (["--algos", "ppo", "--scenarios", "paper", "--seeds", "3-1"], "--seeds '3-1'"),
        (["--algos", "ppo", "--scenarios", "paper", "--seeds", "x"], "--seeds 'x'"),
        (["--scenarios", "paper"], "a sweep needs --algos"),
        (["--algos", "ppo", "--scenarios", "paper", "--resume"], "resumes its interrupted runs"),
        (["--algos", "ppo", "--scenarios", "paper", "--cpus-per-run", "0"], "--cpus-per-run=0"),
        (["--algos", "ppo", "sac", "--scenarios", "paper", "--tune", "2"], "one algorithm"),
        (["--algo", "ppo", "--scenario", "paper", "--tune", "0"], "--tune=0"),
    ],
)
def test_sweep_user_errors_are_value_errors(tmp_path: Path, args: list[str], message: str) -> None:
    with pytest.raises(ValueError, match=message.replace("(", r"\(")):
        cli.main([*args, "--out", str(tmp_path / "x")])


def test_search_space_errors_name_the_entry(tmp_path: Path) -> None:
    from shipcourse.training.tune import read_search_space

    path = tmp_path / "c.yml"
    path.write_text("default: {}\nsearch_space:\n  learning_rate: {loguniform: [0, 1]}\n")
    with pytest.raises(
        ValueError, match=r"search_space.learning_rate: loguniform needs LOW < HIGH"
    ):
        read_search_space(path)
    path.write_text("default: {}\n")
    with pytest.raises(ValueError, match="has no search_space"):
        read_search_space(path)


def test_parse_seeds_and_run_arguments() -> None:
    assert plan.parse_seeds(["0", "3-5", "4"]) == [0, 3, 4, 5]
    args = options.build_parser(sweep=True).parse_args([*PPO, "--timesteps", "64", "--out", "o"])
    run = plan.Run("ppo", "frigate-turns", 7, Path("o/ppo-frigate-turns-s7"))
    argv = plan.run_argv(args, run, resume=True)
    assert argv[:8] == ["--algo", "ppo", "--scenario", "frigate-turns", "--seed", "7", "--out",
                        str(run.dir)]  # fmt: skip
    assert argv[-1] == "--resume" and "--timesteps" in argv and argv.count("--hp") == 2
    assert not options.is_sweep(plan.run_argv(args, run, resume=False))  # a run is not a sweep
    # A search's trial: no --out (the trial's folder) and no --config (the trial's block).
    trial = plan.run_argv(args, plan.Run("ppo", "frigate-turns", 7, None), False, pass_config=False)
    assert "--out" not in trial and "--config" not in trial and "--timesteps" in trial


def test_single_run_parser_requires_algo_and_scenario_and_the_sweep_parser_does_not() -> None:
    with pytest.raises(SystemExit):
        options.build_parser().parse_args(["--scenario", "paper"])
    args = options.build_parser(sweep=True).parse_args(["--scenarios", "paper"])
    assert args.algo is None and args.scenarios == ["paper"]
    # A fresh parser each time: building the sweep parser changes nothing in the other.
    with pytest.raises(SystemExit):
        options.build_parser().parse_args(["--algo", "ppo"])
