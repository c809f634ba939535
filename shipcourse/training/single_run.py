"""One ``train.py`` run: pick the config block, build the (randomized, optionally normalized)
training envs, build or restore the model, train with checkpoints and held-out evaluation, then
save the final policy and the run's metadata JSON.

    python train.py --algo ppo --scenario paper
    python train.py --algo sac --scenario frigate-turns --out runs/x --resume   # after a kill

:func:`main` is the run: sweeps and searches (:mod:`shipcourse.training.sweep`,
:mod:`shipcourse.training.tune`) call it once per run with the arguments of
:func:`shipcourse.training.plan.run_argv`; ``train.py`` reaches it through
:mod:`shipcourse.training.cli`.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from shipcourse.util.cli import INTERRUPTED_EXIT, UsageError, key_value, one_line, signals_held

from .config import MAX_ENVS
from .options import build_parser
from .plan import default_evaluation_period, evaluation_period


def key_values(items: list[str], what: str) -> dict[str, Any]:
    """``KEY=VALUE`` strings to a dict, each value read as YAML (numbers, lists, strings)."""
    out = {}
    for item in items:
        try:
            key, value = key_value(item)
        except argparse.ArgumentTypeError as exc:
            raise UsageError(f"argument {what}: {exc}") from None
        out[key] = value
    return out


@dataclass
class Task:
    """What one ``train.py`` call trains: the config block and the env it trains and is judged on."""

    config: dict[str, Any]
    train_scenario: str
    env_kwargs: dict[str, Any]  # training env overrides (the config's and --env's)
    task_kwargs: dict[str, Any]  # --env: overrides of every env, evaluation included
    total: int
    n_envs: int
    out: Path
    stages: list[dict[str, Any]] = field(default_factory=list)


#: Files that mark an --out folder as holding a run (refused unless --resume or --overwrite).
RUN_FILES = ("metadata.json", "final.json", "best.json", "checkpoints/state.json")


def resolve_task(args: argparse.Namespace) -> Task:
    """The config block with --hp applied, the training scenario, totals and the output folder.

    Every bad value is a ``ValueError`` naming the argument or config key and what is allowed.
    """
    from ship_course_env.scenarios import list_scenarios, make_scenario, randomized_variant

    from .config import CONFIG_DIR, check_hyperparameters, load_config

    config = load_config(args.algo, args.scenario, args.config)
    config.update(key_values(args.hp, "--hp"))
    where = f"config {args.config or CONFIG_DIR / (args.algo + '.yml')} with --hp"
    check_hyperparameters(args.algo, config, where)
    task_kwargs = key_values(args.env, "--env")
    env_kwargs = dict(config.get("env_kwargs") or {})
    train_scenario = env_kwargs.pop("scenario", None) or randomized_variant(args.scenario)
    if not isinstance(train_scenario, str) or train_scenario not in list_scenarios():
        raise UsageError(
            f"{where}: env_kwargs scenario={train_scenario!r}; allowed: "
            + ", ".join(list_scenarios())
        )
    env_kwargs.update(task_kwargs)
    for name, kwargs, what in (
        (args.scenario, task_kwargs, "--env"),
        (train_scenario, env_kwargs, f"--env / env_kwargs of {where}"),
    ):
        try:
            make_scenario(name, **kwargs)
        except (TypeError, ValueError) as exc:
            raise UsageError(f"{what}: {exc}") from None
    total = int(args.timesteps if args.timesteps is not None else float(config["n_timesteps"]))
    n_envs = int(args.n_envs if args.n_envs is not None else config.get("n_envs", 1))
    if n_envs > MAX_ENVS:
        raise UsageError(f"argument --n-envs: {n_envs}: allowed: an integer in [1, {MAX_ENVS}]")
    return Task(config, train_scenario, env_kwargs, task_kwargs, total, n_envs, output_dir(args))


def output_dir(args: argparse.Namespace) -> Path:
    """``--out``, checked writable, or a new unique folder under ``runs/``."""
    from shipcourse.util.atomic import check_writable_dir
    from shipcourse.util.locks import unique_run_dir

    from .config import base_scenario

    if args.out is None:
        if args.resume:
            raise UsageError("argument --resume: needs --out, the folder of the run to continue")
        return unique_run_dir("runs", f"{args.algo}-{base_scenario(args.scenario)}-s{args.seed}-")
    return check_writable_dir(Path(args.out))  # ValueError naming the folder


def claim_run_dir(args: argparse.Namespace, out: Path) -> Any:
    """Lock ``out`` for this run; refuse a folder holding a run unless --resume or --overwrite
    (which removes the old run's files first)."""
    import shutil

    from shipcourse.util.locks import OutputDirError, claim_output_dir

    lock = claim_output_dir(
        out,
        RUN_FILES,
        overwrite=args.overwrite,
        resume=args.resume,
        flags="--resume (to continue it) or --overwrite (to replace it)",
    )
    for name in ("checkpoints", "tb"):  # SB3 and the checkpoints write into them: no links
        if (out / name).is_symlink():
            lock.release()
            raise OutputDirError(
                f"output folder {out}: {out / name} is a symlink; refusing to write through it "
                "(remove it, or choose another folder)"
            )
    if args.overwrite and not args.resume:
        for path in out.glob("*"):
            if path.name in ("checkpoints", "tb"):
                shutil.rmtree(path, ignore_errors=True)
            elif path.name.startswith(("best.", "final.", "metadata.")):
                path.unlink(missing_ok=True)
    return lock


def build_or_restore(
    args: argparse.Namespace, task: Task, venv: Any, action: dict[str, Any]
) -> tuple[Any, dict[str, Any]]:
    """A fresh model, or the last checkpoint of an interrupted run (``--resume``), and the run state."""
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.vec_env import VecNormalize

    from . import run_state
    from .checkpoints import check_checkpoint_files, read_checkpoint_state
    from .config import model_kwargs, normalize_kwargs

    algo_cls = {"ppo": PPO, "sac": SAC}[args.algo]
    norm = normalize_kwargs(task.config)
    ckpt_dir = task.out / "checkpoints"
    if not args.resume:
        state: dict[str, Any] = {
            "algo": args.algo,
            "scenario": args.scenario,
            "seed": args.seed,
            "total_timesteps": task.total,
            "wall_time": 0.0,
            "best_score": None,
            "action_map": action,
        }
        if norm is not None:
            gamma = float(task.config.get("gamma", 0.99))
            venv = VecNormalize(venv, gamma=gamma, **norm)
        try:
            model = algo_cls(
                task.config.get("policy", "MlpPolicy"),
                venv,
                seed=args.seed,
                tensorboard_log=str(task.out / "tb"),
                verbose=0,
                **model_kwargs(task.config),
            )
        except (TypeError, ValueError, AssertionError) as exc:
            raise UsageError(
                f"config with --hp: the {args.algo} model rejects these hyperparameters: "
                f"{one_line(exc) or type(exc).__name__}"
            ) from None
        if "warm_start" in task.config:
            state["warm_start"] = warm_start_model(args, task, model, action)
        return model, state
    state = read_checkpoint_state(ckpt_dir / "state.json")
    check_checkpoint_files(ckpt_dir, norm is not None)
    if (state["algo"], state["scenario"]) != (args.algo, args.scenario):
        raise ValueError(f"--resume: {task.out} holds a {state['algo']} run on {state['scenario']}")
    # The same total as the interrupted run, unless --timesteps extends it (a curriculum
    # stage: resume with other env overrides and a larger total).
    task.total = int(state["total_timesteps"]) if args.timesteps is None else task.total
    done = int(state["num_timesteps"])
    if args.timesteps is None and task.total <= done:
        raise ValueError(
            f"--resume: the run is complete ({done} steps of its {task.total}-step total); "
            f"pass --timesteps N with N > {done} to train it further"
        )
    if task.total < done:
        raise ValueError(
            f"--timesteps={task.total}: the run already has {done} steps; "
            f"give more than {done} to train it further"
        )
    state["total_timesteps"] = task.total
    # Checkpoints are trusted files (the run's own, see docs/security.md): SB3's loaders unpickle.
    try:
        if norm is not None:
            venv = VecNormalize.load(str(ckpt_dir / "last_vecnormalize.pkl"), venv)
        model = algo_cls.load(
            str(ckpt_dir / "last_model.zip"), env=venv, tensorboard_log=str(task.out / "tb")
        )
        if (ckpt_dir / "last_replay_buffer.pkl").exists() and hasattr(model, "load_replay_buffer"):
            model.load_replay_buffer(str(ckpt_dir / "last_replay_buffer.pkl"))
        # The generators and the envs mid-episode (pickle-free), so the run continues exactly.
        continued = run_state.resume(model, ckpt_dir / run_state.FILE, env_spec(args, task, action))
    except Exception as exc:  # SB3 raises many kinds for a damaged or mismatched checkpoint
        raise ValueError(
            f"--resume: the checkpoint in {ckpt_dir} cannot be loaded: {one_line(exc)}"
        ) from None
    print(f"resuming at step {model.num_timesteps} of {task.total}: {continued}", flush=True)
    return model, state


def warm_start_model(
    args: argparse.Namespace, task: Task, model: Any, action: dict[str, Any]
) -> dict[str, Any]:
    """Clone the config's ``warm_start`` teacher into a fresh ``model`` (docs/training.md);
    the record that labels the run's policies."""
    from agents.action_map import ActionMap

    from .config import normalize_kwargs
    from .env import make_vec_env
    from .warm_start import warm_start

    norm = normalize_kwargs(task.config) or {}
    normalized = normalize_kwargs(task.config) is not None
    if normalized and norm.get("norm_obs", True) and norm.get("norm_reward", True):
        raise UsageError(
            "warm_start: with normalize norm_obs: true needs norm_reward: false (the observation "
            "statistics are fitted to the teacher's rollouts and then frozen, which would "
            "freeze the reward's too)"
        )
    entry = dict(task.config["warm_start"])
    if normalized and norm.get("norm_reward", True):
        entry["value"] = 0  # the value targets would be in other units than training's
    vec = "native" if args.vec == "native" else "dummy"
    print("warm start: collecting teacher rollouts and cloning them", flush=True)
    record = warm_start(
        model,
        lambda n, seed, overrides: make_vec_env(
            task.train_scenario,
            n,
            seed,
            vec,
            {**task.env_kwargs, **overrides},
            action,
            history_depth(task.config),
        ),
        args.scenario,
        ActionMap(**action),
        entry,
        float(task.config.get("gamma", 0.99)),
        args.seed,
    )
    print(f"warm start: {record['samples']} samples, losses {record['losses']}", flush=True)
    return record


def env_spec(args: argparse.Namespace, task: Task, action: dict[str, Any]) -> dict[str, Any]:
    """What makes two runs' training envs the same (a checkpoint's run state fits only those)."""
    from dataclasses import asdict

    from agents.action_map import ActionMap

    spec = {
        "vec": args.vec,
        "n_envs": task.n_envs,
        "train_scenario": task.train_scenario,
        "env_kwargs": task.env_kwargs,
        "action_map": asdict(ActionMap(**action)),
    }
    if history_depth(task.config) > 1:  # only then: earlier runs' checkpoints still fit
        spec["observation_history"] = history_depth(task.config)
    return spec


def history_depth(config: dict[str, Any]) -> int:
    """How many observations the policy reads (the block's ``observation_history``, default 1)."""
    return int(config.get("observation_history", 1))


def make_callbacks(
    args: argparse.Namespace,
    task: Task,
    state: dict[str, Any],
    action_map: Any,
    meta: dict[str, Any],
    started: float,
) -> tuple[Any, Any]:
    """The checkpoint callback (every ``--checkpoint-every`` steps) and the held-out evaluation
    (every ``--eval-every`` steps, keeping ``best.*``), linked so checkpoints carry its state."""
    from dataclasses import asdict

    from .callbacks import HeldOutEval, ResumableCheckpoint

    prior_wall = float(state.get("wall_time", 0.0))
    total = task.total
    checkpoint = ResumableCheckpoint(
        task.out / "checkpoints",
        args.checkpoint_every or max(total // 20, 1),
        state,
        started,
        prior_wall,
    )
    checkpoint.env_spec = env_spec(args, task, asdict(action_map))
    best = state.get("best_score")
    # PPO evaluates between rollouts, every whole number of them.
    rollout = int(task.config.get("n_steps", 2048)) * task.n_envs if args.algo == "ppo" else 0
    every = evaluation_period(args.eval_every, default_evaluation_period(total), rollout)
    evaluator = HeldOutEval(
        task.out,
        every,
        args.scenario,
        args.eval_episodes,
        action_map,
        meta,
        task.task_kwargs,
        best_score=best if best is not None else float("-inf"),
        history=state.get("eval_history", []),
        verbose=1,
        wall_clock=lambda: prior_wall + time.time() - started,
        rollout=rollout,
        last_step=state.get("last_eval_step"),
    )
    # A warm-started run also scores the cloned policy itself, before any RL update.
    evaluator.evaluate_at_start = "warm_start" in state and not args.resume
    checkpoint.evaluator = evaluator
    return checkpoint, evaluator


def main(
    argv: Sequence[str] | None = None,
    *,
    extra_callbacks: Callable[[Any], list[Any]] | None = None,
) -> int:
    """Train one policy; ``ValueError`` for bad input (the CLI turns it into exit code 2).

    ``extra_callbacks(evaluator)``: more SB3 callbacks for the run, given its held-out evaluator
    (a search reports through it). Returns 0, or 130 when Ctrl-C or SIGTERM ended training (a
    checkpoint is saved first).
    """
    args = build_parser().parse_args(argv)  # bad values: one line and exit code 2
    task = resolve_task(args)  # config, --hp and --env checked before anything heavy loads
    # Heavy imports after the checks so that --help, typos and bad values are instant.
    import torch

    torch.set_num_threads(args.threads)
    lock = claim_run_dir(args, task.out)  # held until the run ends
    try:
        return train(args, task, extra_callbacks)
    finally:
        lock.release()


def train(
    args: argparse.Namespace,
    task: Task,
    extra_callbacks: Callable[[Any], list[Any]] | None = None,
) -> int:
    """Build, train, evaluate and save (the body of :func:`main`, in a locked --out folder)."""
    from stable_baselines3.common.utils import set_random_seed

    from agents.action_map import ActionMap

    from .checkpoints import read_checkpoint_state
    from .config import wrapper_kwargs
    from .env import make_vec_env

    # 1. Training envs: the randomized scenario, through the config's action map (a resumed run
    # keeps the map its model was trained with).
    previous = {}
    if args.resume:
        previous = read_checkpoint_state(task.out / "checkpoints" / "state.json")
    action = previous.get("action_map") or wrapper_kwargs(task.config)
    action_map = ActionMap(**action)
    set_random_seed(args.seed)
    venv = make_vec_env(
        task.train_scenario,
        task.n_envs,
        args.seed,
        args.vec,
        task.env_kwargs,
        action,
        history_depth(task.config),
    )
    # 2. A fresh model, or the last checkpoint of an interrupted run.
    model, state = build_or_restore(args, task, venv, action)
    # 3. Callbacks: checkpoints and held-out evaluation (keeps best.*).
    meta = run_metadata(args, task, state, action_map, int(model.num_timesteps))
    started = time.time()
    checkpoint, evaluator = make_callbacks(args, task, state, action_map, meta, started)
    # 4. Train to the total; Ctrl-C and SIGTERM end training with a checkpoint.
    extra = extra_callbacks(evaluator) if extra_callbacks else []
    if not learn(args, task, model, checkpoint, evaluator, extra):
        return INTERRUPTED_EXIT
    # 5. Final evaluation, final policy and the run's metadata.
    finish(task.out, model, evaluator, meta, float(state.get("wall_time", 0.0)) - started)
    return 0


def run_metadata(
    args: argparse.Namespace, task: Task, state: dict[str, Any], action_map: Any, step: int
) -> dict[str, Any]:
    """The policy files' metadata, with this invocation recorded as a stage in ``state`` (a
    resumed run may train on other env overrides)."""
    from .checkpoints import policy_metadata

    stage = {
        "from_step": step,
        "to_step": task.total,
        "train_scenario": task.train_scenario,
        "env_kwargs": task.env_kwargs,
    }
    state.setdefault("stages", []).append(stage)
    meta = policy_metadata(args.algo, args.scenario, action_map, task.config, args.seed)
    if state.get("warm_start"):
        meta["warm_start"] = state["warm_start"]
    if history_depth(task.config) > 1:
        meta["observation_history"] = history_depth(task.config)
    meta.update(
        train_scenario=task.train_scenario,
        env_kwargs=task.env_kwargs,
        task_kwargs=task.task_kwargs,
        n_envs=task.n_envs,
        total_timesteps=task.total,
        stages=state["stages"],
    )
    return meta


def learn(
    args: argparse.Namespace,
    task: Task,
    model: Any,
    checkpoint: Any,
    evaluator: Any,
    extra: list[Any],
) -> bool:
    """Train ``model`` to the task's total (a resumed run counts the steps it already has) and
    checkpoint; ``False`` when Ctrl-C or SIGTERM ended training (checkpoint saved, message
    printed)."""
    remaining = task.total - model.num_timesteps
    if remaining <= 0:
        # Already at the total (--resume of a run stopped right at it): nothing to learn, but
        # the final checkpoint and evaluation still need the callbacks bound to the model, and
        # a logger, which learn() would have set up (its records go nowhere: nothing trained).
        from stable_baselines3.common.logger import Logger

        model.set_logger(Logger(folder=None, output_formats=[]))
        checkpoint.init_callback(model)
        evaluator.init_callback(model)
    try:
        if remaining > 0:
            model.learn(
                total_timesteps=remaining,
                callback=[checkpoint, evaluator, *extra],
                reset_num_timesteps=not args.resume,
                tb_log_name=args.algo,
                progress_bar=not args.no_progress,
            )
    except KeyboardInterrupt as exc:
        with signals_held():
            # Mid-rollout: the steps taken so far count (SAC's buffer holds them all).
            checkpoint.num_timesteps = model.num_timesteps
            checkpoint.save(exact=False)
        print(
            f"train.py: interrupted ({str(exc) or 'Ctrl-C'}) at step {model.num_timesteps} of "
            f"{task.total}; checkpoint saved in {task.out / 'checkpoints'}; continue with the "
            f"same command plus --out {task.out} --resume",
            file=sys.stderr,
            flush=True,
        )
        return False
    checkpoint.save()
    return True


def finish(out: Path, model: Any, evaluator: Any, meta: dict[str, Any], wall_offset: float) -> None:
    """Final evaluation, ``final.*`` and ``metadata.json``; ``wall_offset + time.time()`` is the
    run's wall time (the prior stages' included)."""
    from shipcourse.util.atomic import atomic_write_text

    from .checkpoints import save_policy

    final_metrics = evaluator.run()
    wall = wall_offset + time.time()
    meta.update(
        steps=int(model.num_timesteps),
        wall_time_s=round(wall, 1),
        final_eval=final_metrics,
        best_score=evaluator.best_score,
        eval_history=evaluator.history,
    )
    save_policy(model, model.get_vec_normalize_env(), out / "final", meta)
    atomic_write_text(out / "metadata.json", json.dumps(meta, indent=2, default=str) + "\n")
    print(
        f"done: {model.num_timesteps} steps in {wall:.0f} s in {out}; final eval: "
        + ", ".join(f"{k}={v:.4g}" for k, v in final_metrics.items()),
        flush=True,
    )
