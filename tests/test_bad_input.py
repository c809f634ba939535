"""Bad input, one test each: the error names the offending field or path and what is allowed.

Covers: NaN/inf actions, wrong action shape or dtype, unknown scenario,
out-of-range or wrong-typed ``make`` kwargs (every validated field), ``reset(options=...)`` with
unknown keys or bad values, ``step`` before ``reset``, a missing or corrupt model file, unknown
agent/algorithm/scenario names on the command line, an unwritable output folder. The command-line
tools run as real subprocesses: they must exit non-zero and print no traceback for user errors.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import ResetNeeded

import ship_course_env
from agents import list_agents, make_agent
from ship_course_env import list_scenarios
from ship_course_env.scenario_checks import RANGES, REFERENCE_RANGES, SCHEDULE_RANGES
from ship_course_env.scenarios import make_scenario

ROOT = Path(__file__).resolve().parent.parent
PYTHON = sys.executable


def make(scenario: str = "paper", **kwargs):
    return gym.make("ShipCourse-v0", scenario=scenario, **kwargs)


def run_cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [PYTHON, *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
        env={"MPLBACKEND": "Agg", "PATH": "/usr/bin:/bin", "PYTHONHASHSEED": "0"},
    )


def assert_user_error(proc: subprocess.CompletedProcess, *needles: str) -> None:
    """Non-zero exit, no traceback, and a message that contains every needle."""
    assert proc.returncode not in (0, None), proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout, proc.stderr
    for needle in needles:
        assert needle in proc.stderr, (needle, proc.stderr)


# ---- actions ------------------------------------------------------------------------------------
@pytest.mark.parametrize("scenario", ["paper", "frigate-waves-random"])
@pytest.mark.parametrize(
    "action, match",
    [
        (np.array([np.nan], np.float32), r"finite \(no NaN or inf\)"),
        (np.array([np.inf], np.float32), "finite"),
        (np.array([-np.inf], np.float64), "finite"),
        ([float("nan")], "finite"),
        (float("inf"), "finite"),
        (np.array([0.1, 0.2], np.float32), r"shape \(2,\): expected \(1,\)"),
        (np.zeros((1, 1), np.float32), r"shape \(1, 1\): expected \(1,\)"),
        (np.zeros(0, np.float32), r"shape \(0,\)"),
        ("left", r"must be numeric .*with shape \(1,\)"),
        ({"rudder": 0.1}, "numeric"),
        (1j, "numeric"),
    ],
)
def test_bad_action_is_a_value_error_naming_the_action(scenario, action, match):
    env = make(scenario)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match) as err:
        env.step(action)
    assert "action" in str(err.value)


@pytest.mark.parametrize(
    "action",
    [
        "0.5",
        b"1",
        True,
        np.array(["0.1"]),
        np.array([True]),
        np.array([1], dtype=object),
        np.array([1 + 0j]),
    ],
    ids=repr,
)
def test_wrong_action_dtype_is_a_value_error_naming_the_dtype(action):
    """Found by this suite: these used to be converted silently (a string '0.5' steered)."""
    env = make("frigate-turns")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action has dtype .*: must be numeric"):
        env.step(action)
    venv = gym.make_vec("ShipCourse-v0", num_envs=2, scenario="frigate-turns")
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="must be numeric"):
        venv.step(np.array([[action], [action]], dtype=np.asarray(action).dtype))


def test_step_before_reset_names_the_fix():
    for env in (ship_course_env.ShipCourseEnv(), make()):
        with pytest.raises(ResetNeeded, match="reset"):
            env.step(np.zeros(1, np.float32))


def test_step_after_the_episode_ended_names_the_fix():
    env = make("paper")
    env.reset(seed=0)
    terminated = False
    while not terminated:
        _, _, terminated, _, _ = env.step(np.ones(1, np.float32))
    with pytest.raises(ResetNeeded, match="reset"):
        env.step(np.zeros(1, np.float32))


# ---- make kwargs -------------------------------------------------------------------------------
def test_unknown_scenario_lists_the_valid_names():
    with pytest.raises(ValueError) as err:
        make("atlantis")
    message = str(err.value)
    assert "'atlantis'" in message
    for name in list_scenarios():
        assert name in message
    with pytest.raises(ValueError, match="unknown scenario"):
        make(None)  # type: ignore[arg-type]


def _out_of_range(name: str) -> list[object]:
    low, high, low_open = RANGES[name]
    values: list[object] = [math.nan, "1.0", None, [1.0], True]
    values.append(low if low_open else low - max(1.0, abs(low)))
    if math.isfinite(high):
        values += [high * 2 + 1, math.inf]
    return values


@pytest.mark.parametrize(
    "name, value",
    [(name, value) for name in sorted(RANGES) for value in _out_of_range(name)],
    ids=lambda v: repr(v),
)
def test_every_numeric_field_rejects_bad_values_naming_field_and_range(name, value):
    scenario = "frigate-turns" if name == "speed" else "paper"
    with pytest.raises(ValueError) as err:
        make(scenario, **{name: value})
    message = str(err.value)
    assert message.startswith(f"{name}="), message
    assert "range" in message or "must be" in message, message


@pytest.mark.parametrize(
    "scenario, key, value, needle",
    [
        ("paper", "phi0_level", 0.0, "phi0_level=0.0: allowed range is (0.0, 1000000.0]"),
        ("paper", "phi0_omega", 1e308, "phi0_omega"),
        ("paper", "phi0_phase", "three", "phi0_phase='three': must be a number"),
        ("paper", "ref_amplitudes", ["a"], "ref_amplitudes=['a']: every entry must be a number"),
        ("paper", "ref_amplitudes", [1.0, 2.0], "ref_amplitudes=(1.0, 2.0)"),
        ("paper", "ref_omegas", 0.5, "ref_omegas=0.5: must be a flat sequence"),
        ("paper", "ref_bias", math.inf, "ref_bias=inf"),
        ("frigate-turns", "ref_initial", None, "ref_initial=None"),
        ("frigate-turns", "ref_omega", 0.0, "ref_omega=0.0: allowed range is [1e-06, 100.0]"),
        ("frigate-turns", "ref_headings", [[0.1]], "ref_headings"),
        ("mariner-slowdown", "phi0_speed_ratio", 0.0, "phi0_speed_ratio"),
        ("mariner-slowdown", "phi0_duration", -1.0, "phi0_duration"),
        ("paper", "model_error", 2.0, "model_error=2.0: relative errors must lie in [-0.9, 0.9]"),
        ("paper", "model_error", ["", "", ""], "model_error=['', '', ''"),
        ("paper", "model_error", (0.1, 0.2), "three numbers"),
        ("paper", "model_error", math.nan, "model_error=nan"),
        # An integer too large for a float (found by the --env property): OverflowError before.
        ("paper", "model_error", 10**400, "relative errors must lie in"),
        ("paper", "model_error", (0.1, -(10**309), 0.0), "relative errors must lie in"),
        ("paper", "model_error_random", "yes", "model_error_random='yes': must be True or False"),
        ("paper", "randomize", 1, "randomize=1: must be True or False"),
        ("paper", "start_on_reference", "no", "start_on_reference='no': must be True or False"),
        (
            "paper",
            "action_mode",
            "torque",
            "action_mode='torque': must be one of ('angle', 'rate')",
        ),
        ("paper", "max_substep", 1e-200, "max_substep=1e-200"),
        ("paper", "speed", 9.0, "speed: scenario 'paper' has no ship model"),
        ("frigate-turns", "phi1", 0.1, "phi1: on scenario 'frigate-turns'"),
        ("frigate-turns", "phi0_value", 0.1, "phi0_value: on scenario 'frigate-turns'"),
        ("frigate-turns", "speed", 30.0, "speed=30.0: the Norrbin frigate data cover 6.0 to 12.0"),
        ("paper", "warp_drive", 1, "unknown parameter 'warp_drive' for scenario 'paper'; allowed:"),
        ("paper", "rudder_penalty", 0.2, "rudder_penalty=0.2 > survival_bonus=0.1"),
        ("paper", "survival_bonus", 0.0, "need rudder_penalty <= survival_bonus"),
    ],
)
def test_structured_fields_reject_bad_values_with_a_clear_message(scenario, key, value, needle):
    with pytest.raises(ValueError) as err:
        make(scenario, **{key: value})
    assert needle in str(err.value), str(err.value)


def test_schedule_and_reference_ranges_cover_every_field():
    """Every phi0_* and ref_* keyword of every scenario has a documented range."""
    import dataclasses

    for name in list_scenarios():
        sc = make_scenario(name)
        for f in dataclasses.fields(sc.phi0_schedule):
            assert f.name in SCHEDULE_RANGES, (name, f.name)
        for f in dataclasses.fields(sc.reference):
            assert f.name in REFERENCE_RANGES, (name, f.name)


def test_bad_render_mode_lists_the_allowed():
    with pytest.raises(ValueError, match=r"render_mode='ascii': allowed \['human', 'rgb_array'\]"):
        make(render_mode="ascii")


def test_explicit_override_is_not_redrawn_on_a_randomized_variant():
    """``paper-random`` with ``phi0_offset=1.5`` keeps 1.5 (it used to be silently redrawn)."""
    env = make("paper-random", phi0_offset=1.5, horizon=0.01)
    levels = set()
    for seed in range(4):
        env.reset(seed=seed)
        sc = env.unwrapped.episode_scenario
        assert sc.phi0_schedule.offset == 1.5
        levels.add(sc.phi0_schedule.level)
    assert len(levels) == 4  # the other randomized parameters are still drawn


# ---- reset options -----------------------------------------------------------------------------
def test_unknown_reset_option_lists_the_allowed_keys():
    env = make()
    with pytest.raises(ValueError) as err:
        env.reset(seed=0, options={"teleport": True, "initial_yaw": 0.0})
    message = str(err.value)
    assert "'teleport'" in message
    for key in ("initial_yaw", "initial_yaw_rate", "model_error"):
        assert key in message


@pytest.mark.parametrize(
    "options, needle",
    [
        ({"initial_yaw": math.nan}, "initial_yaw=nan"),
        ({"initial_yaw": 1e3}, "initial_yaw=1000.0: allowed range is [-100.0, 100.0]"),
        ({"initial_yaw_rate": "fast"}, "initial_yaw_rate='fast': must be a number"),
        ({"model_error": 5.0}, "model_error=5.0"),
    ],
)
def test_bad_reset_option_value_names_it(options, needle):
    env = make("frigate-turns")
    with pytest.raises(ValueError) as err:
        env.reset(seed=0, options=options)
    assert needle in str(err.value)
    obs, _ = env.reset(seed=0)  # the env is still usable
    assert np.all(np.isfinite(obs))


# ---- agents ------------------------------------------------------------------------------------
def test_unknown_agent_lists_the_valid_names():
    with pytest.raises(ValueError) as err:
        make_agent("hal9000", make())
    message = str(err.value)
    assert "'hal9000'" in message
    for name in list_agents():
        assert name in message


def _copy_policy(src: Path, dst_dir: Path) -> Path:
    stem = src.with_suffix("")
    for path in stem.parent.glob(stem.name + ".*"):
        (dst_dir / path.name).write_bytes(path.read_bytes())
    return dst_dir / src.name


def _corrupt(path: Path, how: str) -> None:
    data = path.read_bytes()
    if how == "empty":
        path.write_bytes(b"")
    elif how == "truncated-half":
        path.write_bytes(data[: len(data) // 2])
    elif how == "truncated-tail":
        path.write_bytes(data[:-30])
    elif how == "garbage":
        path.write_bytes(np.random.default_rng(0).bytes(len(data)))
    elif how == "flipped":
        mid = len(data) // 2
        path.write_bytes(
            data[:mid] + bytes(b ^ 0xFF for b in data[mid : mid + 200]) + data[mid + 200 :]
        )
    elif how == "wrong-zip":
        with zipfile.ZipFile(path, "w") as zf:
            zf.writestr("hello.txt", "not a policy")
    elif how == "json-garbage":
        path.write_text("{not json")
    elif how.startswith("norm-"):
        # The normalization statistics live in the metadata JSON (no pickle file).
        meta = json.loads(data)
        assert meta["normalization"] is not None
        if how == "norm-not-stats":
            meta["normalization"] = {"a": 1}
        elif how == "norm-wrong-shape":
            meta["normalization"]["mean"] = [0.0, 0.0, 0.0]
        else:
            meta["normalization"]["var"][2] = float("nan")
        path.write_text(json.dumps(meta))
    elif how == "json-missing-key":
        meta = json.loads(data)
        meta.pop("action_map")
        path.write_text(json.dumps(meta))
    else:
        raise AssertionError(how)


@pytest.mark.parametrize(
    "suffix, how",
    [
        (".zip", "empty"),
        (".zip", "truncated-half"),
        (".zip", "truncated-tail"),
        (".zip", "garbage"),
        (".zip", "flipped"),
        (".zip", "wrong-zip"),
        (".json", "json-garbage"),
        (".json", "json-missing-key"),
        (".json", "norm-not-stats"),
        (".json", "norm-wrong-shape"),
        (".json", "norm-nan-var"),
    ],
)
def test_corrupt_model_file_is_a_clear_error_naming_the_path(
    tiny_frigate_policy, tmp_path, suffix, how
):
    policy = _copy_policy(tiny_frigate_policy, tmp_path)
    target = policy.with_suffix("").with_name(policy.stem + suffix)
    assert target.exists(), sorted(p.name for p in tmp_path.iterdir())
    _corrupt(target, how)
    env = make("frigate-turns")
    with pytest.raises(ValueError) as err:
        make_agent("ppo", env, path=policy)
    assert str(target) in str(err.value), str(err.value)


@pytest.mark.parametrize("missing", [".zip", ".json"])
def test_missing_model_file_names_the_path(tiny_frigate_policy, tmp_path, missing):
    policy = _copy_policy(tiny_frigate_policy, tmp_path)
    target = policy.with_suffix("").with_name(policy.stem + missing)
    target.unlink()
    with pytest.raises(FileNotFoundError) as err:
        make_agent("ppo", make("frigate-turns"), path=policy)
    assert str(target) in str(err.value)


def test_intact_copy_of_the_policy_loads_and_acts(tiny_frigate_policy, tmp_path):
    """Control for the corruption tests: the untouched copy loads and gives a finite action."""
    policy = _copy_policy(tiny_frigate_policy, tmp_path)
    env = make("frigate-turns")
    agent = make_agent("ppo", env, path=policy)
    obs, info = env.reset(seed=0)
    agent.reset()
    action = agent.act(obs, info)
    assert env.action_space.contains(np.asarray(action, np.float32))


# ---- command line ----------------------------------------------------------------------------
# Two real subprocesses check the scripts' exit status and that no traceback is printed; the
# other user errors run the same entry points in-process (much faster: no interpreter start and
# no torch import per case), where an unexpected exception would fail the test just the same.
EVAL_QUICK = ("--no-progress", "--no-figures", "--no-robustness", "--workers", "0")


def test_evaluate_script_unknown_agent_exits_2_without_traceback(tmp_path):
    proc = run_cli("evaluate.py", "--agents", "hal9000", *EVAL_QUICK, "--out", str(tmp_path))
    assert proc.returncode == 2
    assert_user_error(proc, "hal9000", "valid:", "zg", "pid")


def test_train_script_unknown_algorithm_exits_2_without_traceback(tmp_path):
    proc = run_cli("train.py", "--algo", "dqn", "--scenario", "paper", "--out", str(tmp_path))
    assert proc.returncode == 2
    assert_user_error(proc, "dqn", "ppo", "sac")


def evaluate_main(argv: list[str], capsys) -> tuple[int, str]:
    from shipcourse.benchmark.cli import main

    try:
        code = main(argv)
    except SystemExit as exc:  # argparse usage errors
        code = exc.code
    return code, capsys.readouterr().err


@pytest.mark.parametrize(
    "args, needles",
    [
        (("--agents", "hal9000", "zg"), ("hal9000", "valid:", "azg-sinh")),
        (("--agents", "zg", "--scenarios", "atlantis"), ("atlantis", "paper-random")),
        (("--seeds", "zero"), ("--seeds",)),
        (("--dt", "nan"), ("--dt",)),
        (("--dt", "20"), ("dt=20.0", "(0.0, 10.0]")),
        (("--horizon", "-1"), ("--horizon",)),
        (("--workers", "-1"), ("--workers",)),
        (("--bogus",), ("unrecognized arguments: --bogus",)),
    ],
)
def test_evaluate_user_errors_exit_nonzero_with_a_message(args, needles, tmp_path, capsys):
    code, err = evaluate_main([*args, *EVAL_QUICK, "--out", str(tmp_path / "out")], capsys)
    assert code not in (0, None)
    for needle in needles:
        assert needle in err, (needle, err)


@pytest.mark.parametrize(
    "args, needles",
    [
        (("--algo", "ppo", "--scenario", "atlantis"), ("atlantis", "paper-random")),
        (("--algo", "ppo", "--scenario", "paper", "--timesteps", "-5"), ("--timesteps",)),
        (("--algo", "ppo", "--scenario", "paper", "--env", "dt=-1"), ("dt=-1",)),
        (("--algo", "ppo", "--scenario", "paper", "--env", "warp=1"), ("warp",)),
        (
            ("--algo", "ppo", "--scenario", "paper", "--config", "/nonexistent.yml"),
            ("/nonexistent.yml",),
        ),
        (("--algo", "ppo", "--scenario", "paper", "--resume"), ("--resume", "state.json")),
    ],
)
def test_train_user_errors_exit_2_with_a_message(args, needles, tmp_path, capsys):
    import train

    assert train.run([*args, "--no-progress", "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    for needle in needles:
        assert needle in err, (needle, err)


def test_train_missing_required_option_is_a_usage_error(capsys):
    import train

    with pytest.raises(SystemExit) as exc:
        train.main(["--scenario", "paper"])
    assert exc.value.code == 2
    assert "--algo" in capsys.readouterr().err


def _unwritable_folders(tmp_path: Path) -> list[Path]:
    """Folders no one can create files in: under a regular file (works as root too), and, when
    not root, a folder without write permission."""
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    folders = [blocker / "out"]
    if os.geteuid() != 0:
        locked = tmp_path / "locked"
        locked.mkdir()
        locked.chmod(0o500)
        folders.append(locked / "out")
    return folders


def test_unwritable_output_folder_evaluate(tmp_path, capsys):
    for folder in _unwritable_folders(tmp_path):
        argv = ["--agents", "zg", "--scenarios", "paper", *EVAL_QUICK, "--horizon", "0.01"]
        code, err = evaluate_main([*argv, "--out", str(folder)], capsys)
        assert code not in (0, None)
        assert str(folder) in err, err


def test_unwritable_output_folder_train(tmp_path):
    import train

    for folder in _unwritable_folders(tmp_path):
        with pytest.raises(ValueError) as err:
            train.main(["--algo", "ppo", "--scenario", "paper", "--timesteps", "64",
                        "--no-progress", "--out", str(folder)])  # fmt: skip
        assert str(folder) in str(err.value)


def test_train_resume_with_a_corrupt_checkpoint_names_the_file(tmp_path):
    import train

    state = tmp_path / "run" / "checkpoints" / "state.json"
    state.parent.mkdir(parents=True)
    state.write_text("{bad")
    with pytest.raises(ValueError) as err:
        train.main(
            [
                "--algo",
                "ppo",
                "--scenario",
                "frigate-turns",
                "--resume",
                "--no-progress",
                "--out",
                str(tmp_path / "run"),
            ]
        )
    assert str(state) in str(err.value) and "corrupt" in str(err.value)
