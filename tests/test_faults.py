"""Faults: killed training resumes, interrupted evaluation keeps its episodes, writes are atomic.

* ``train.py`` killed with SIGKILL mid-run (no chance to clean up) resumes with ``--resume`` from
  its last checkpoint and ends at exactly the requested total timesteps (PPO and SAC, tiny budgets).
* ``evaluate.py`` interrupted with SIGINT (in-process and with worker processes, the signal sent to
  the whole process group as a terminal's Ctrl-C does) exits 130 and leaves valid results files
  holding every episode finished so far.
* ``shipcourse.util.atomic``: a writer killed with SIGKILL at random moments never leaves a
  partial file; a failure before the rename leaves the old file and no temporary file; and the
  project's result and model writers (evaluation results, saved policies, training checkpoints)
  keep the previous file intact when a write fails, i.e. they go through a rename.
"""

from __future__ import annotations

import csv
import hashlib
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from shipcourse.util import atomic as _atomic

ROOT = Path(__file__).resolve().parent.parent
PYTHON = sys.executable
ENV = {"MPLBACKEND": "Agg", "PATH": "/usr/bin:/bin", "PYTHONHASHSEED": "0", "PYTHONUNBUFFERED": "1"}
# Generous limits for a loaded 2-core machine; they bound waiting, they are not assertions.
STARTUP_LIMIT = 240.0


def _sigint_default() -> None:
    # A suite started in the background (``pytest ... &`` from a script, nohup) inherits SIGINT
    # ignored, and Python then installs no Ctrl-C handler: the SIGINT tests' children would
    # never see their Ctrl-C (the write loop below then runs forever). Children start with the
    # default disposition, as from a terminal.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _spawn(args: list[str], log: Path) -> subprocess.Popen:
    # A new session: the child is its own process group, so killpg reaches it and its workers
    # and nothing else.
    return subprocess.Popen(
        [PYTHON, *args],
        cwd=ROOT,
        env=ENV,
        stdout=log.open("w"),
        stderr=subprocess.STDOUT,
        start_new_session=True,
        preexec_fn=_sigint_default,
    )


def _wait_for(predicate, proc: subprocess.Popen, limit: float, what: str) -> None:
    deadline = time.monotonic() + limit
    while not predicate():
        if proc.poll() is not None:
            pytest.fail(f"process ended (rc={proc.returncode}) before {what}")
        if time.monotonic() > deadline:
            os.killpg(proc.pid, signal.SIGKILL)
            pytest.fail(f"gave up waiting for {what}")
        time.sleep(0.02)


def _read_json(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


# ---- train.py: SIGKILL, then --resume ------------------------------------------------------------
TRAIN_CASES = {
    # Rollouts of n_steps * n_envs = 128 steps: PPO ends exactly on a multiple of it.
    "ppo": (
        2048,
        ["--n-envs", "2", "--hp", "n_steps=64", "--hp", "batch_size=64", "--hp", "n_epochs=2"],
    ),
    "sac": (
        768,
        [
            "--n-envs", "1", "--hp", "learning_starts=64", "--hp", "batch_size=32",
            "--hp", "buffer_size=5000", "--hp", "policy_kwargs=dict(net_arch=[16, 16])",
        ],
    ),
}  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize("algo", sorted(TRAIN_CASES))
@pytest.mark.forks
def test_train_killed_with_sigkill_resumes_to_the_total(algo, tmp_path):
    total, extra = TRAIN_CASES[algo]
    out = tmp_path / "run"
    args = [
        "train.py", "--algo", algo, "--scenario", "frigate-turns", "--env", "horizon=5",
        "--timesteps", str(total), "--checkpoint-every", "128", "--eval-every", str(10 * total),
        "--eval-episodes", "1", "--threads", "1", "--no-progress", "--seed", "3",
        "--out", str(out), *extra,
    ]  # fmt: skip
    state_path = out / "checkpoints" / "state.json"

    def mid_run() -> bool:
        state = _read_json(state_path)
        return state is not None and 256 <= state["num_timesteps"] < total

    proc = _spawn(args, tmp_path / "first.log")
    _wait_for(mid_run, proc, STARTUP_LIMIT, "a mid-run checkpoint")
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL

    # What the kill left: a complete checkpoint (the state JSON is written last, atomically).
    state = _read_json(state_path)
    assert state is not None and 256 <= state["num_timesteps"] < total
    assert zipfile.is_zipfile(out / "checkpoints" / "last_model.zip")
    assert not (out / "metadata.json").exists()  # the killed run never finished
    killed_at = state["num_timesteps"]

    resumed = subprocess.run(
        [PYTHON, *args, "--resume"], cwd=ROOT, env=ENV, capture_output=True, text=True,
        timeout=600,
    )  # fmt: skip
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    line = next(x for x in resumed.stdout.splitlines() if x.startswith("resuming at step"))
    start = int(line.split()[3])
    assert killed_at <= start < total, line  # from the last checkpoint, not from zero

    final_state = json.loads(state_path.read_text())
    assert final_state["num_timesteps"] == total
    metadata = json.loads((out / "metadata.json").read_text())
    assert metadata["steps"] == total
    assert metadata["total_timesteps"] == total
    assert zipfile.is_zipfile(out / "final.zip")


# ---- evaluate.py: SIGINT ------------------------------------------------------------------------
EPISODE_KEYS = ("agent", "scenario", "seed", "return", "rmse", "crashed", "t_end")


@pytest.mark.slow
@pytest.mark.parametrize("workers", ["0", "2"])
@pytest.mark.forks
def test_evaluate_sigint_keeps_finished_episodes(workers, tmp_path):
    out = tmp_path / "results"
    # Batches of 100 full episodes, 6 agents x 4 scenarios of them (24 batches); the
    # interrupt comes after the first periodic save (every second here instead of 15 s), which
    # follows the first finished batch.
    n_seeds, agents = 100, ("zg", "pid", "zd", "azg", "azg-ps", "azg-sinh")
    scenarios = ("frigate-turns-random", "frigate-waves-random", "mariner-slowdown-random",
                 "paper-random")  # fmt: skip
    args = [
        "evaluate.py", "--agents", *agents, "--scenarios", *scenarios,
        "--seeds", str(n_seeds), "--workers", workers, "--save-every", "1",
        "--no-robustness", "--no-figures", "--no-progress", "--out", str(out),
    ]  # fmt: skip
    results = out / "results.json"

    def some_saved() -> bool:  # a periodic save of an unfinished run
        doc = _read_json(results)
        return doc is not None and len(doc["episodes"]) >= 1 and not doc["meta"]["complete"]

    proc = _spawn(args, tmp_path / "eval.log")
    _wait_for(some_saved, proc, STARTUP_LIMIT, "a periodic save with finished episodes")
    saved_before = len(_read_json(results)["episodes"])
    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C reaches the whole foreground process group
    try:
        rc = proc.wait(timeout=600)  # an upper bound only: the machine may be loaded
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    log = (tmp_path / "eval.log").read_text()
    assert rc == 130, log
    assert "Traceback" not in log, log

    doc = json.loads(results.read_text())
    episodes = doc["episodes"]
    assert saved_before <= len(episodes) < len(agents) * len(scenarios) * n_seeds
    assert doc["meta"]["interrupted"] is True and doc["meta"]["complete"] is False
    assert doc["meta"]["episodes_done"] == len(episodes)
    for ep in episodes:
        for key in EPISODE_KEYS:
            assert key in ep, (key, ep)
        assert ep["agent"] in agents and ep["scenario"] in scenarios
    # The CSV holds the same episodes, and no temporary file is left behind.
    with (out / "results.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(episodes)
    assert sorted((r["agent"], int(r["seed"])) for r in rows) == sorted(
        (e["agent"], e["seed"]) for e in episodes
    )
    leftovers = [p.name for p in out.iterdir() if ".tmp" in p.name]
    assert not leftovers, (leftovers, log)


# ---- atomic writes ------------------------------------------------------------------------------
# The writers run with ``python -S`` (no site-packages: they import the standard library and the
# atomic-write helper by path only), which starts in about a third of the time; the Ctrl-C test
# starts 80 of them.
WRITER = textwrap.dedent(
    """
    import hashlib, importlib.util, json, sys
    # The helper alone, by path: importing the package would spend seconds compiling numba.
    spec = importlib.util.spec_from_file_location("_atomic", sys.argv[2])
    atomic = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(atomic)
    path = sys.argv[1]
    k = 0
    while True:
        payload = ("%d-" % k) * 200_000  # ~1 MB: writes take long enough to be killed mid-way
        atomic.atomic_write_json(path, {"k": k, "payload": payload,
                                        "sha": hashlib.sha256(payload.encode()).hexdigest()})
        print("wrote", k, flush=True)  # version k is complete on disk
        k += 1
    """
)


@pytest.mark.slow
def test_writer_killed_at_random_moments_never_leaves_a_partial_file(tmp_path):
    """A plain ``open``/``write`` writer fails this test every time (checked by hand).

    No wall-clock race: kill ``j`` comes after the writer has reported ``j + 1`` complete
    versions (plus a small random delay, so kills land at different points of the next write),
    so the file must then hold a complete version ``k >= j`` however slow the disk is."""
    path = tmp_path / "results.json"
    rng = np.random.default_rng(0)
    for j in range(6):
        proc = subprocess.Popen(
            [PYTHON, "-S", "-c", WRITER, str(path), _atomic.__file__],
            cwd=ROOT, env=ENV, stdout=subprocess.PIPE, text=True,
        )  # fmt: skip
        for k in range(j + 1):
            assert proc.stdout.readline().split() == ["wrote", str(k)]
        time.sleep(float(rng.uniform(0.0, 0.02)))
        proc.kill()  # SIGKILL: no cleanup handler runs
        proc.wait()
        proc.stdout.close()
        doc = json.loads(path.read_text())
        assert hashlib.sha256(doc["payload"].encode()).hexdigest() == doc["sha"]
        assert doc["k"] >= j, "a version the writer reported complete was lost"


INTERRUPTED_WRITER = textwrap.dedent(
    """
    import importlib.util, os, sys
    spec = importlib.util.spec_from_file_location("_atomic", sys.argv[2])
    atomic = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(atomic)
    os.fsync = lambda fd: None  # small fast writes: creating the temp file is most of the time
    print("ready", flush=True)
    while True:
        atomic.atomic_write_text(sys.argv[1], "x" * 10)
    """
)


@pytest.mark.slow
@pytest.mark.forks
def test_ctrl_c_during_writes_never_leaves_a_temporary_file(tmp_path):
    """SIGINT at random moments of a write loop: no stray ``.tmp`` file, ever. With
    ``tempfile.mkstemp`` (name known only after the file exists) about 1 run in 20 left one
    (11 of 200 measured, fsync off)."""
    rng = np.random.default_rng(0)
    leftovers = []
    for k in range(80):
        folder = tmp_path / str(k)
        folder.mkdir()
        proc = subprocess.Popen(
            [PYTHON, "-S", "-c", INTERRUPTED_WRITER, str(folder / "r.json"), _atomic.__file__],
            cwd=ROOT, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
            preexec_fn=_sigint_default,
        )  # fmt: skip
        assert proc.stdout.readline().strip() == "ready"
        time.sleep(rng.uniform(0.001, 0.02))
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=120)  # an upper bound only: a child that ignores Ctrl-C fails here
        leftovers += [p.name for p in folder.iterdir() if p.name != "r.json"]
    assert not leftovers


def test_failed_write_keeps_old_file_and_removes_temporary(tmp_path):
    path = tmp_path / "summary.csv"
    _atomic.atomic_write_text(path, "old\n")
    with pytest.raises(RuntimeError), _atomic.atomic_open(path) as f:
        f.write("new, half")
        raise RuntimeError("disk full")
    with pytest.raises(KeyboardInterrupt), _atomic.atomic_open(path, "wb") as f:
        f.write(b"new")
        raise KeyboardInterrupt
    with pytest.raises(ValueError, match="Out of range float values are not JSON compliant"):
        _atomic.atomic_write_json(path, {"rmse": float("nan")})

    def bad_writer(name: str) -> None:
        Path(name).write_text("partial")
        raise OSError("killed")

    with pytest.raises(OSError):
        _atomic.atomic_write_with(path, bad_writer)
    assert path.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.csv"]


def test_atomic_file_has_normal_permissions_and_content(tmp_path):
    path = tmp_path / "models" / "x.zip"
    path.parent.mkdir()
    _atomic.atomic_write_with(path, lambda name: Path(name).write_bytes(b"PK"), suffix=".zip")
    assert path.read_bytes() == b"PK"
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask


def test_check_writable_dir(tmp_path):
    assert _atomic.check_writable_dir(tmp_path / "a" / "b").is_dir()
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(ValueError, match="exists and is not a folder"):
        _atomic.check_writable_dir(blocker)
    with pytest.raises(ValueError, match="cannot be created"):
        _atomic.check_writable_dir(blocker / "sub")
    with pytest.raises(ValueError, match="does not exist"):
        _atomic.check_writable_dir(tmp_path / "missing", create=False)


def _fail_renames(monkeypatch: pytest.MonkeyPatch) -> None:
    """From now on every rename fails, as a crash between writing and publishing would."""

    def boom(src, dst, *args, **kwargs):
        raise OSError("simulated crash before the rename")

    monkeypatch.setattr(os, "replace", boom)
    monkeypatch.setattr(os, "rename", boom)


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def test_evaluation_results_are_written_atomically(tmp_path, monkeypatch):
    from shipcourse.benchmark.output import write_results

    meta = {"run": "test"}
    episode = {k: 0 for k in EPISODE_KEYS} | {"agent": "zg", "scenario": "paper"}
    write_results(tmp_path, meta, [episode], [], [], [])
    before = _snapshot(tmp_path)
    assert {"results.json", "results.csv", "summary.csv"} <= set(before)

    _fail_renames(monkeypatch)
    with pytest.raises(OSError, match="simulated crash"):
        write_results(tmp_path, {"run": "second"}, [episode, episode], [], [], [])
    assert _snapshot(tmp_path) == before


def test_policy_and_checkpoint_files_are_written_atomically(tmp_path, monkeypatch):
    sb3 = pytest.importorskip("stable_baselines3")
    import gymnasium as gym

    from shipcourse import training

    env = gym.make("ShipCourse-v0", scenario="frigate-turns", horizon=1.0)
    model = sb3.PPO("MlpPolicy", env, n_steps=16, batch_size=16, device="cpu",
                    policy_kwargs={"net_arch": [4]})  # fmt: skip
    stem = tmp_path / "ppo-frigate-turns"
    training.save_policy(model, None, stem, {"algo": "ppo", "action_map": {}})
    checkpoint = training.ResumableCheckpoint(tmp_path / "ckpt", 1, {"algo": "ppo"}, time.time())
    checkpoint.init_callback(model)
    checkpoint.save()
    before = _snapshot(tmp_path), _snapshot(tmp_path / "ckpt")
    assert {"ppo-frigate-turns.zip", "ppo-frigate-turns.json"} <= set(before[0])
    assert {"last_model.zip", "state.json"} <= set(before[1])

    _fail_renames(monkeypatch)
    model.learn(16)  # the model changes, so a non-atomic save would change the files
    with pytest.raises(OSError, match="simulated crash"):
        training.save_policy(model, None, stem, {"algo": "ppo", "action_map": {}, "v": 2})
    with pytest.raises(OSError, match="simulated crash"):
        checkpoint.save()
    assert (_snapshot(tmp_path), _snapshot(tmp_path / "ckpt")) == before


@pytest.mark.slow
def test_every_evaluate_output_is_written_through_a_rename(tmp_path, monkeypatch):
    """For each file an evaluation writes: a crash just before publishing that file leaves its
    previous version intact (found results.md written in place; fixed by its owner)."""
    from shipcourse.benchmark.cli import main

    out = tmp_path / "run"
    argv = ["--agents", "zg", "pid", "--scenarios", "frigate-turns", "--horizon", "5",
            "--workers", "0", "--no-robustness", "--no-progress", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    # The run's lock file (.lock) is not a result: it is rewritten by each run on purpose.
    names = sorted(p.name for p in out.iterdir() if p.is_file() and p.name != ".lock")
    assert {"results.json", "results.csv", "summary.csv", "results.md"} <= set(names)
    real_replace = os.replace
    in_place = []
    for name in names:
        before = (out / name).read_bytes()

        def replace(src, dst, *args, _name=name, **kwargs):
            if os.fspath(dst).endswith(_name):
                raise OSError(f"simulated crash before renaming {_name}")
            return real_replace(src, dst, *args, **kwargs)

        monkeypatch.setattr(os, "replace", replace)
        try:
            # other episodes: every file's content changes (--overwrite: the folder holds results)
            main([*argv, "--horizon", "6", "--overwrite"])
        except OSError:
            pass
        monkeypatch.setattr(os, "replace", real_replace)
        if (out / name).read_bytes() != before:
            in_place.append(name)
    assert not in_place, f"written in place (not atomically): {in_place}"
