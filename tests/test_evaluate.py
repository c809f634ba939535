"""The benchmark runner and its command line, on tiny selections with short horizons."""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from rich.console import Console

import agents
from agents.base import Agent
from ship_course_env.metrics import EPISODE_METRICS
from shipcourse.benchmark import EVAL_SEED_BASE, plan, run_evaluation
from shipcourse.benchmark.cli import main
from shipcourse.benchmark.plan import MODEL_ERRORS
from shipcourse.benchmark.runner import run_episode

SCENARIO = "frigate-turns-random"
SHORT = {"horizon": 30.0}  # 300 steps of 0.1 s
TINY = ["--agents", "t-zero", "--scenarios", "paper", "--horizon", "0.1"]  # 100 steps


class ZeroRudder(Agent):
    """Never steers."""

    def act(self, observation, info):
        return np.zeros(1, dtype=np.float32)


class Proportional(Agent):
    """A crude PD on the observed error (not a controller of the benchmark)."""

    def act(self, observation, info):
        return np.clip([-2.0 * observation[0] - 2.0 * observation[1]], -1.0, 1.0).astype(np.float32)


class NoPolicy(Agent):
    def __init__(self, env):
        raise FileNotFoundError(f"no shipped policy for scenario {env.scenario.name!r}")

    def act(self, observation, info):  # pragma: no cover - never built
        raise AssertionError


class EmitsNaN(Agent):
    def act(self, observation, info):
        return np.array([np.nan if info["t"] > 1.0 else 0.0], dtype=np.float32)


class Interrupts(Agent):
    """Finishes its first two episodes, then behaves like a user pressing Ctrl-C."""

    episodes = 0

    def reset(self):
        super().reset()
        Interrupts.episodes += 1
        if Interrupts.episodes > 2:
            raise KeyboardInterrupt

    def act(self, observation, info):
        return np.zeros(1, dtype=np.float32)


class DiesHard(Agent):
    """Kills its worker process (as the OOM killer would) on its first step."""

    def act(self, observation, info):
        os._exit(3)


@pytest.fixture
def registered(monkeypatch):
    """Register the test agents for one test (the real registry is left as it was)."""
    for name, cls in [
        ("t-zero", ZeroRudder),
        ("t-pd", Proportional),
        ("t-nopolicy", NoPolicy),
        ("t-nan", EmitsNaN),
        ("t-interrupt", Interrupts),
        ("t-dies", DiesHard),
    ]:
        monkeypatch.setitem(agents._REGISTRY, name, (cls, "test agent"))
    Interrupts.episodes = 0


@pytest.mark.slow
@pytest.mark.forks
def test_small_run_writes_files_with_keys(registered, tmp_path):
    out = tmp_path / "run"
    res = run_evaluation(
        ["t-zero", "t-pd"],
        [SCENARIO],
        2,
        env_kwargs=SHORT,
        workers=2,
        out_dir=out,
        progress=False,
    )
    assert not res.interrupted and not res.failed and not res.skipped
    for name in (
        "results.json",
        "results.csv",
        "summary.csv",
        "results.md",
        "summary.png",
        f"trajectories_{SCENARIO}.png",
    ):
        assert (out / name).stat().st_size > 0, name
    doc = json.loads((out / "results.json").read_text())
    assert set(doc) >= {"meta", "episodes", "summary", "skipped", "failed"}
    assert doc["meta"]["complete"] is True
    assert doc["meta"]["seeds"] == {SCENARIO: [EVAL_SEED_BASE, EVAL_SEED_BASE + 1]}
    eps = doc["episodes"]
    assert len(eps) == 4
    assert {(e["agent"], e["seed"]) for e in eps} == {
        (a, s) for a in ("t-zero", "t-pd") for s in (EVAL_SEED_BASE, EVAL_SEED_BASE + 1)
    }
    for e in eps:
        assert set(e) >= {"agent", "scenario", "seed", "sweep", *EPISODE_METRICS}
        assert e["scenario"] == SCENARIO and e["t_end"] == pytest.approx(30.0)
        assert e["crashed"] is False and e["steps"] == 300
    assert [(s["agent"], s["episodes"]) for s in doc["summary"]] == [("t-zero", 2), ("t-pd", 2)]
    for s in doc["summary"]:
        assert set(s["rmse"]) == {"n", "mean", "std", "ci95"}
        assert s["crash_rate"] == 0.0
    with open(out / "results.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4
    assert {"agent", "scenario", "seed", "return", "rmse", "crashed", "t_end"} <= set(rows[0])
    # a randomized scenario gives the two seeds different episodes; the agents differ too
    zero = sorted((e for e in eps if e["agent"] == "t-zero"), key=lambda e: e["seed"])
    assert zero[0]["return"] != zero[1]["return"]
    pd = sorted((e for e in eps if e["agent"] == "t-pd"), key=lambda e: e["seed"])
    assert pd[0]["return"] != zero[0]["return"]


def test_episode_record_matches_a_plain_loop(registered):
    # The runner's return and end time are those of a hand-written Gymnasium loop.
    env = gym.make("ShipCourse-v0", scenario=SCENARIO, **SHORT)
    agent = Proportional(env)
    rec = run_episode(env, agent, EVAL_SEED_BASE + 3, record=True)
    obs, info = env.reset(seed=EVAL_SEED_BASE + 3)
    total, done = 0.0, False
    while not done:
        obs, r, term, trunc, info = env.step(agent.act(obs, info))
        total += r
        done = term or trunc
    assert rec["return"] == pytest.approx(total, rel=1e-12)
    assert rec["t_end"] == pytest.approx(info["t"])
    traj = rec["trajectory"]
    assert traj["t"][-1] == pytest.approx(info["t"]) and len(traj["t"]) == len(traj["yaw"])


def test_unbuildable_agent_is_skipped_and_failure_reported(registered, tmp_path):
    res = run_evaluation(
        ["t-zero", "t-nopolicy", "t-nan"],
        ["frigate-turns"],
        1,
        env_kwargs=SHORT,
        workers=0,
        out_dir=tmp_path,
        progress=False,
    )
    assert [(s["agent"], s["scenario"]) for s in res.skipped] == [("t-nopolicy", "frigate-turns")]
    assert "no shipped policy" in res.skipped[0]["reason"]
    assert [f["agent"] for f in res.failed] == ["t-nan"]
    assert "finite" in res.failed[0]["reason"]
    assert [e["agent"] for e in res.episodes] == ["t-zero"]
    doc = json.loads((tmp_path / "results.json").read_text())
    assert doc["skipped"][0]["agent"] == "t-nopolicy" and doc["failed"][0]["agent"] == "t-nan"


@pytest.mark.forks
def test_dead_worker_fails_its_episodes_instead_of_hanging(registered, tmp_path):
    res = run_evaluation(
        ["t-dies"], [SCENARIO], 2, env_kwargs=SHORT, workers=2, out_dir=tmp_path, progress=False
    )
    assert not res.episodes and len(res.failed) == 2
    assert all("worker process died" in f["reason"] for f in res.failed)
    assert json.loads((tmp_path / "results.json").read_text())["failed"]


@pytest.mark.slow
def test_robustness_map(registered, tmp_path):
    res = run_evaluation(
        ["t-zero"],
        ["paper"],
        env_kwargs={"horizon": 0.2},
        robustness=True,
        map_scenarios=("paper",),
        map_seeds=2,
        workers=0,
        out_dir=tmp_path,
        progress=False,
    )
    rob = [s for s in res.summary if s["sweep"] == "robustness"]
    assert {s["axis"] for s in rob} == {
        "phi0",
        "drift",
        "both",
        "action_delay",
        "sensor_noise",
        "dt",
    }
    phi0 = [s for s in rob if s["axis"] == "phi0"]
    assert [s["level"] for s in phi0] == sorted([0.0, *MODEL_ERRORS])
    # the nominal cell is the main episode (run once); the deterministic cells run once, the
    # noise cells over the map's seeds
    main_paper = next(s for s in res.summary if s["sweep"] == "main")
    assert next(s for s in phi0 if s["level"] == 0.0)["return"] == main_paper["return"]
    noise = [s for s in rob if s["axis"] == "sensor_noise" and s["level"] > 0]
    assert noise and all(s["episodes"] == 2 for s in noise)
    eps = res.episodes
    assert sum(e["sweep"] == "main" for e in eps) == 1
    by_axis = {(e["axis"], e["level"]): e for e in eps if e["sweep"] == "robustness"}
    assert by_axis[("phi0", -0.5)]["perturbation"]["model_error"] == [-0.5, 0.0, 0.0]
    assert by_axis[("drift", 0.1)]["perturbation"]["model_error"] == [0.0, 0.1, 0.1]
    assert by_axis[("action_delay", 0.005)]["perturbation"]["action_delay"] == 0.005
    assert by_axis[("dt", 0.01)]["perturbation"]["dt"] == 0.01
    for e in eps:  # the results contract
        assert set(e["perturbation"]) == {
            "model_error", "action_delay", "yaw_noise_std", "yaw_rate_noise_std", "dt",
        }  # fmt: skip
        assert "autopilot_cost" in e and e["autopilot_cost"] >= 0.0
    doc = json.loads((tmp_path / "results.json").read_text())
    assert {m["axis"] for m in doc["margins"]} >= {"phi0", "dt"}
    # the map's description names its scenarios and seeds, the run its workers (killed
    # run._map_meta__mutmut_28, run._meta__mutmut_63 and __mutmut_78)
    assert doc["meta"]["robustness"]["scenarios"] == ["paper"]
    assert set(doc["meta"]["robustness"]["axes"]) == {"paper"}
    assert doc["meta"]["robustness"]["seeds_stochastic_cells"] == 2
    assert doc["meta"]["workers"] == 0
    assert (tmp_path / "map_phi0.png").stat().st_size > 0
    assert "Robustness margins" in (tmp_path / "results.md").read_text()


def test_deterministic_scenarios_run_once_with_zero_interval(registered, tmp_path):
    res = run_evaluation(
        ["t-pd"], ["paper", "frigate-turns-random"], 3, env_kwargs={"horizon": 1.0},
        workers=0, out_dir=tmp_path, progress=False, make_figures=False,
    )  # fmt: skip
    per = {}
    for e in res.episodes:
        per.setdefault(e["scenario"], []).append(e["seed"])
    assert per == {"paper": [EVAL_SEED_BASE], "frigate-turns-random": [10_000, 10_001, 10_002]}
    assert res.meta["deterministic_scenarios"] == ["paper"]
    assert "runs once" in res.meta["deterministic_note"]
    md = (tmp_path / "results.md").read_text()
    assert "runs once" in md and "±" not in md.split("frigate")[0]
    # identical values: exactly zero spread, never a rounding artefact
    from shipcourse.benchmark.statistics import mean_std_ci

    stat = mean_std_ci([3993.123456789] * 3)
    assert stat["std"] == 0.0 and stat["ci95"] == 0.0 and stat["mean"] == 3993.123456789


@pytest.mark.slow
def test_policy_option_runs_a_plain_sb3_zip(tmp_path):
    sb3 = pytest.importorskip("stable_baselines3")
    env = gym.make("ShipCourse-v0", scenario="frigate-turns", horizon=20.0)
    model = sb3.PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0)
    model.learn(64)
    path = tmp_path / "mine.zip"
    model.save(path)  # a plain SB3 archive: no sidecar JSON
    out = tmp_path / "run"
    argv = ["--agents", "zero", "--policy", f"mine={path}", "--scenarios", "frigate-turns"]
    code = main([*argv, "--horizon", "20", "--workers", "0", "--no-progress", "--out", str(out)])
    assert code == 0
    doc = json.loads((out / "results.json").read_text())
    mine = [e for e in doc["episodes"] if e["agent"] == "mine"]
    assert len(mine) == 1 and mine[0]["steps"] == 200 and not doc["skipped"]
    # the identity action map: the policy's deterministic action is the env's action
    from shipcourse.benchmark.policies import policy_agent

    agent = policy_agent(path, env.unwrapped)
    obs, info = env.reset(seed=0)
    expected, _ = model.predict(obs, deterministic=True)
    np.testing.assert_allclose(agent.act(obs, info), expected, rtol=1e-5, atol=1e-6)
    from shipcourse.benchmark.policies import parse_policy_args

    with pytest.raises(ValueError, match="NAME=PATH"):
        parse_policy_args(["nothing"])
    assert parse_policy_args([f"dir={tmp_path}"]) == {"dir/mine": str(path)}


@pytest.mark.slow
def test_policy_option_runs_a_residual_policy_file(tmp_path):
    # A residual learner's file (a training run's best.zip) under another name: the same
    # episodes as the shipped agent it copies (before, it loaded as a plain policy and failed
    # on the 14-feature observation).
    import shutil

    from agents.learned import MODELS_DIR

    for suffix in (".zip", ".json"):
        shutil.copy(MODELS_DIR / f"ppo_gain-frigate-turns{suffix}", tmp_path / f"best{suffix}")
    out = tmp_path / "run"
    argv = ["--agents", "ppo-gain", "--policy", f"mine={tmp_path / 'best.zip'}"]
    argv += ["--scenarios", "frigate-turns", "--horizon", "20", "--workers", "0"]
    assert main([*argv, "--no-progress", "--out", str(out)]) == 0
    doc = json.loads((out / "results.json").read_text())
    assert not doc["skipped"]
    rows = {e["agent"]: e for e in doc["episodes"]}
    assert rows["mine"]["steps"] == 200
    for key in ("return", "rmse", "crashed"):
        assert rows["mine"][key] == rows["ppo-gain"][key]
    # both learners run next to their base law (one row, read from the policies' metadata),
    # and the learning gain pairs each with it
    assert doc["meta"]["agents"] == ["ppo-gain", "mine", "zd:gamma=0.2"]
    assert doc["meta"]["base_rows"] == {"zd:gamma=0.2": ["frigate-turns"]}
    assert rows["mine"]["base_spec"] == rows["ppo-gain"]["base_spec"] == "zd:gamma=0.2"
    entry = doc["learning_gain"]["mine"]["frigate-turns"]
    assert entry["base_spec"] == "zd:gamma=0.2" and entry["n_seeds"] == 1
    ratio = rows["mine"]["rmse"] / rows["zd:gamma=0.2"]["rmse"]
    assert entry["rmse_ratio"]["value"] == pytest.approx(ratio, rel=1e-12)
    assert "Learning gain" in (out / "results.md").read_text()
    from shipcourse.benchmark.policies import policy_agent

    env = gym.make("ShipCourse-v0", scenario="frigate-waves")
    with pytest.raises(ValueError, match="trained for scenario"):
        policy_agent(tmp_path / "best.zip", env.unwrapped)
    # Without its metadata the file cannot say which learner and base law it was trained with.
    (tmp_path / "best.json").unlink()
    with pytest.raises(ValueError, match=r"residual learner.*learner.*residual_law"):
        policy_agent(tmp_path / "best.zip", env.unwrapped)


def test_interrupt_keeps_finished_episodes(registered, tmp_path):
    # Two batches of two episodes: the first finishes, the second is interrupted at its start.
    console = Console(record=True, width=160)
    res = run_evaluation(
        ["t-interrupt"],
        [SCENARIO, "frigate-waves"],
        2,
        env_kwargs=SHORT,
        workers=0,
        out_dir=tmp_path,
        progress=False,
        console=console,
    )
    assert res.interrupted
    doc = json.loads((tmp_path / "results.json").read_text())
    assert doc["meta"]["complete"] is False and doc["meta"]["interrupted"] is True
    assert len(doc["episodes"]) == 2 and doc["summary"][0]["episodes"] == 2
    # The user is told what was kept.
    assert "interrupted: 2 of 4 episodes kept" in console.export_text()


def test_skipped_agent_counts_its_episodes(registered):
    """A skipped agent's entry says how many episodes it did not run (one per seed)."""
    res = run_evaluation(
        ["t-nopolicy"], ["frigate-turns-random"], 3, env_kwargs=SHORT, workers=0, progress=False
    )
    assert [(s["scenario"], s["episodes"]) for s in res.skipped] == [("frigate-turns-random", 3)]


@pytest.mark.slow
@pytest.mark.forks
def test_default_workers_are_one_per_core(registered, tmp_path, monkeypatch):
    """``workers=None`` asks for one process per core (a pool of at least 2 for one batch)."""
    monkeypatch.setattr(os, "cpu_count", lambda: 3)
    out = tmp_path / "run"
    res = run_evaluation(["t-zero"], [SCENARIO], 1, env_kwargs=SHORT, out_dir=out, progress=False)
    assert not res.failed and len(res.episodes) == 1
    assert json.loads((out / "results.json").read_text())["meta"]["workers"] == 2


def test_default_plan_batches_and_map_size():
    tasks = plan(["a", "b"], ["paper", "paper-random", "frigate-waves"], robustness=True)
    by = {}
    for t in tasks:
        by.setdefault((t.agent, t.scenario, dict(t.overrides).get("dt", 0.0)), []).append(t)
    # one batch per agent and scenario, plus one per extra dt of the map on the paper case
    assert sorted(k for k in by if k[0] == "a") == sorted(
        [("a", "paper", 0.0), ("a", "paper", 0.002), ("a", "paper", 0.005), ("a", "paper", 0.01),
         ("a", "paper-random", 0.0), ("a", "frigate-waves", 0.0)]
    )  # fmt: skip
    paper = by[("a", "paper", 0.0)][0]
    main_eps = [e for e in paper.episodes if e.sweep == "main"]
    assert [e.seed for e in main_eps] == [EVAL_SEED_BASE] and main_eps[0].record
    rob = [e for e in paper.episodes if e.sweep == "robustness"]
    n_errors = len(MODEL_ERRORS)
    assert sum(e.axis in ("phi0", "drift", "both") for e in rob) == 3 * n_errors
    assert sorted(e.level for e in rob if e.axis == "action_delay") == [
        0.001, 0.002, 0.005, 0.01, 0.02,
    ]  # fmt: skip
    assert len([e for e in rob if e.axis == "sensor_noise"]) == 5 * 3  # 5 levels x 3 seeds
    rnd = by[("a", "paper-random", 0.0)][0]
    assert [e.seed for e in rnd.episodes] == list(range(EVAL_SEED_BASE, EVAL_SEED_BASE + 10))
    assert all(e.sweep == "main" for e in rnd.episodes)  # the map runs on the canonical cases
    assert len(by[("a", "frigate-waves", 0.0)][0].episodes) == 10
    assert tasks == sorted(tasks, key=lambda t: -t.cost)  # longest first
    import pickle

    assert pickle.loads(pickle.dumps(paper)) == paper  # shippable to worker processes / Ray
    # many seeds: batches of at most MAX_BATCH ships (a batch records every step of every ship)
    from shipcourse.benchmark.plan import MAX_BATCH

    big = plan(["a"], ["paper-random"], 150)
    assert [len(t.episodes) for t in big] == [MAX_BATCH, MAX_BATCH, 150 - 2 * MAX_BATCH]
    assert sorted(e.seed for t in big for e in t.episodes) == list(range(10_000, 10_150))


def test_cli_unknown_names_exit_2(registered, capsys, tmp_path):
    assert main(["--agents", "nope", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "unknown agent(s) nope" in err and "t-zero" in err and "Traceback" not in err
    assert main(["--scenarios", "atlantis", "--agents", "t-zero", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "unknown scenario(s) atlantis" in err and "frigate-turns-random" in err


def test_cli_bad_values_and_unwritable_out(registered, capsys, tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    code = main([*TINY, "--out", str(blocker / "sub")])
    assert code == 1
    err = capsys.readouterr().err
    assert "a-file" in err and "Traceback" not in err
    with pytest.raises(SystemExit) as exc:
        main(["--seeds", "0"])
    assert exc.value.code == 2


def test_cli_failed_episodes_exit_1(registered, tmp_path, capsys):
    argv = ["--agents", "t-nan", "--scenarios", "paper", "--horizon", "1.5", "--workers", "0"]
    assert main([*argv, "--no-progress", "--no-figures", "--out", str(tmp_path)]) == 1
    assert "failed" in capsys.readouterr().out


def test_cli_small_run(registered, tmp_path, capsys):
    code = main([*TINY, "--workers", "0", "--no-progress", "--no-figures", "--out", str(tmp_path)])
    assert code == 0
    doc = json.loads((tmp_path / "results.json").read_text())
    assert doc["meta"]["robustness"] == {"enabled": False}  # off when --scenarios is given
    assert doc["meta"]["command"][:3] == ["evaluate.py", "--agents", "t-zero"]
    assert "t-zero" in capsys.readouterr().out


def test_cli_reproduce_paper_calls_the_paper_reproduction(monkeypatch, tmp_path):
    # The flag is wired to shipcourse.paper.reproduce (the reproduction itself is tested there).
    from shipcourse import paper

    calls = []
    monkeypatch.setattr(paper, "reproduce", lambda out_dir: calls.append(Path(out_dir)))
    assert main(["--reproduce-paper", "--out", str(tmp_path / "p")]) == 0
    assert calls == [tmp_path / "p"]


class SlowLaw(ZeroRudder):
    """A law that asks to stay off the robustness map (as a slow MPC would)."""

    robustness_map = False


def test_an_agent_can_keep_off_the_map_and_the_run_says_so(monkeypatch, tmp_path):
    monkeypatch.setitem(agents._REGISTRY, "t-slow", (SlowLaw, "test agent"))
    monkeypatch.setitem(agents._REGISTRY, "t-zero", (ZeroRudder, "test agent"))
    tasks = plan(["t-slow", "t-zero"], ["paper"], robustness=True)
    slow = [e for t in tasks if t.agent == "t-slow" for e in t.episodes]
    assert [e.sweep for e in slow] == ["main"]
    assert any(e.sweep == "robustness" for t in tasks if t.agent == "t-zero" for e in t.episodes)
    res = run_evaluation(["t-slow"], ["frigate-turns"], env_kwargs={"horizon": 5.0},
                         robustness=True, map_scenarios=("frigate-turns",), workers=0,
                         out_dir=tmp_path, progress=False, make_figures=False)  # fmt: skip
    assert res.meta["map_excluded"] == ["t-slow"]
    assert {ep["sweep"] for ep in res.episodes} == {"main"}
    assert "not on the robustness map" in (tmp_path / "results.md").read_text()
    # the registry's lazily imported classes say it too (mpc is too slow for every cell)
    from shipcourse.benchmark.plan import in_map

    assert not in_map("mpc") and in_map("lqg") and in_map("ppo-residual") and in_map("zd")
