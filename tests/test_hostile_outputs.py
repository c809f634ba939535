"""Output folders someone else prepared: no write through a symlink, no lock left by workers.

A ``.lock``, ``results.*`` or ``checkpoints`` that is a symlink (or a hard link, a FIFO) in a
folder the CLI did not create is refused and its target left as it was; a run killed with
SIGKILL leaves no lock behind even while a forked child of it still runs, and pool workers die
with their parent.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from shipcourse.util.atomic import UnsafeDestinationError, atomic_write_json, real_subdir
from shipcourse.util.locks import OutputDirError, RunDirLock

ROOT = Path(__file__).resolve().parent.parent


def victim(tmp_path: Path) -> Path:
    path = tmp_path / "precious.txt"
    path.write_text("do not overwrite\n")
    return path


def test_a_lock_symlink_is_refused_and_its_target_untouched(tmp_path):
    target = victim(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    (out / ".lock").symlink_to(target)
    with pytest.raises(OutputDirError, match=r"symlink") as err:
        RunDirLock(out).acquire()
    assert str(out / ".lock") in str(err.value)
    assert target.read_text() == "do not overwrite\n"


def test_a_dangling_lock_symlink_creates_nothing(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / ".lock").symlink_to(tmp_path / "created-through-the-link")
    with pytest.raises(OutputDirError):
        RunDirLock(out).acquire()
    assert not (tmp_path / "created-through-the-link").exists()


def test_a_lock_hard_link_is_refused_and_its_target_untouched(tmp_path):
    target = victim(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    os.link(target, out / ".lock")
    with pytest.raises(OutputDirError, match=r"hard link"):
        RunDirLock(out).acquire()
    assert target.read_text() == "do not overwrite\n"


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_a_lock_fifo_is_refused(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    os.mkfifo(out / ".lock")
    with pytest.raises(OutputDirError, match=r"not a file"):
        RunDirLock(out).acquire()


def test_a_results_symlink_is_refused_and_kept(tmp_path):
    target = victim(tmp_path)
    link = tmp_path / "results.json"
    link.symlink_to(target)
    with pytest.raises(UnsafeDestinationError, match=r"symlink"):
        atomic_write_json(link, {"a": 1})
    assert link.is_symlink() and target.read_text() == "do not overwrite\n"
    assert [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")] == []


def test_a_checkpoints_symlink_is_refused(tmp_path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    run = tmp_path / "run"
    run.mkdir()
    (run / "checkpoints").symlink_to(elsewhere)
    with pytest.raises(UnsafeDestinationError, match=r"symlink"):
        real_subdir(run, "checkpoints")
    assert real_subdir(run, "fresh").is_dir()
    assert real_subdir(run, "fresh").is_dir()  # an existing real folder is fine


def test_evaluate_refuses_a_symlinked_results_file_with_overwrite(tmp_path, capsys):
    """Through the CLI: ``--overwrite`` into a folder whose results.csv links elsewhere."""
    from shipcourse.benchmark.cli import main

    target = victim(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.csv").symlink_to(target)
    argv = ["--agents", "zero", "--scenarios", "paper", "--horizon", "0.01", "--workers", "0",
            "--no-figures", "--no-progress", "--no-robustness", "--out", str(out), "--overwrite"]  # fmt: skip
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert "results.csv" in err and "symlink" in err and "Traceback" not in err
    assert target.read_text() == "do not overwrite\n" and (out / "results.csv").is_symlink()


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie (dead, not yet reaped by init) counts as gone
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return True


def _wait_gone(pid: int, guard: float = 30.0) -> bool:
    """Poll until ``pid`` is gone (a hang guard, not a timing check)."""
    end = time.monotonic() + guard
    while time.monotonic() < end:
        if not _pid_alive(pid):
            return True
        time.sleep(0.05)
    return False


def _pid_of_a_killed_parent(code: str) -> int:
    """Run ``code`` (which prints a pid, then SIGKILLs itself) in a fresh interpreter; the pid."""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})  # fmt: skip
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    return int(proc.stdout.split()[0])


@pytest.mark.skipif(not hasattr(os, "fork"), reason="no fork here")
def test_a_killed_run_leaves_no_lock_while_its_forked_child_lives(tmp_path):
    out = tmp_path / "out"
    code = (
        "import os, signal, time\n"
        "from shipcourse.util.locks import RunDirLock\n"
        f"RunDirLock({str(out)!r}).acquire()\n"
        "child = os.fork()\n"
        "if child == 0:\n"
        "    null = os.open(os.devnull, os.O_RDWR); os.dup2(null, 1); os.dup2(null, 2)\n"
        "    time.sleep(60); os._exit(0)\n"
        "print(child, flush=True)\n"
        "os.kill(os.getpid(), signal.SIGKILL)\n"
    )
    child = _pid_of_a_killed_parent(code)
    try:
        assert _pid_alive(child)  # the orphan still runs ...
        RunDirLock(out).acquire().release()  # ... and the folder is free
    finally:
        os.kill(child, signal.SIGKILL)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_pool_workers_die_with_their_parent(tmp_path):
    code = (
        "import multiprocessing as mp, os, signal, time\n"
        "from concurrent.futures import ProcessPoolExecutor\n"
        "from shipcourse.benchmark.runner import worker_init\n"
        "pool = ProcessPoolExecutor(1, mp_context=mp.get_context('fork'),"
        " initializer=worker_init)\n"
        "print(pool.submit(os.getpid).result(), flush=True)\n"
        "pool.submit(time.sleep, 60)\n"
        "os.kill(os.getpid(), signal.SIGKILL)\n"
    )
    worker = _pid_of_a_killed_parent(code)
    gone = _wait_gone(worker)
    if not gone:
        os.kill(worker, signal.SIGKILL)
    assert gone, "the worker outlived its killed parent"


@pytest.mark.parametrize("name", ["checkpoints", "tb"])
def test_train_refuses_a_symlinked_checkpoints_or_tb_folder(tmp_path, capsys, name):
    from shipcourse.training.cli import run

    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    out = tmp_path / "run"
    out.mkdir()
    (out / name).symlink_to(elsewhere)
    assert run(["--algo", "ppo", "--scenario", "paper", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "symlink" in err and name in err
    assert list(elsewhere.iterdir()) == []
