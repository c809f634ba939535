"""Train a PPO or SAC policy for ShipCourse-v0 (stable-baselines3, RL Zoo-format configs).

    python train.py --algo ppo --scenario paper
    python train.py --algo sac --scenario frigate-turns --timesteps 100000 --seed 1
    python train.py --algo sac --scenario frigate-turns --out runs/x --resume   # after a kill

The script reads top to bottom: parse arguments, pick the config block, build the (randomized,
optionally normalized) training envs, build or restore the model, train with checkpoints and
held-out evaluation, then save the final policy and the run's metadata JSON. Library pieces live
in ``agents/training.py``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

ALGOS = ("ppo", "sac")
EPILOG = """outputs in --out DIR:
  best.zip / best.json / best.vecnormalize.pkl   best held-out policy (what models/ ships)
  final.zip / final.json / ...                   the policy at the end of training
  metadata.json                                  run metadata and final evaluation metrics
  checkpoints/                                   last checkpoint (model, replay buffer, stats,
                                                 step count) for --resume
  tb/                                            TensorBoard logs (tensorboard --logdir DIR/tb)
"""


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--algo", required=True, help="learning algorithm: ppo or sac")
    p.add_argument(
        "--scenario",
        required=True,
        help="scenario to learn (see ship_course_env.list_scenarios()); training uses "
        "its randomized variant NAME-random unless the config says otherwise, "
        "evaluation uses held-out seeds of NAME and NAME-random",
    )
    p.add_argument(
        "--timesteps",
        type=int,
        default=None,
        help="total environment steps (default: n_timesteps of the config block)",
    )
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        help="seed of torch, the model and the training envs (env i gets seed+i)",
    )
    p.add_argument(
        "--n-envs",
        type=int,
        default=None,
        help="parallel training envs (default: n_envs of the config block, else 1)",
    )
    p.add_argument(
        "--config",
        default=None,
        help="RL Zoo-format YAML with a block per scenario and a 'default' block "
        "(default: configs/ALGO.yml)",
    )
    p.add_argument(
        "--out", default=None, help="output directory (default: runs/ALGO-SCENARIO-sSEED)"
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in --out from its last checkpoint (model, SAC replay buffer, "
        "normalization stats, step count) to the same total timesteps; with --timesteps, to "
        "that new total (e.g. a curriculum stage with other --hp env_kwargs)",
    )
    p.add_argument(
        "--vec",
        default="dummy",
        help="vector env: dummy (one process), subproc (one process per env) or "
        "native (the batched ship_course_env.vector_env, when available)",
    )
    p.add_argument(
        "--eval-every",
        type=int,
        default=None,
        help="held-out evaluation period in steps (default: a tenth of the budget)",
    )
    p.add_argument(
        "--eval-episodes",
        type=int,
        default=3,
        help="held-out randomized seeds per evaluation (plus the canonical episode)",
    )
    p.add_argument(
        "--checkpoint-every",
        type=int,
        default=None,
        help="checkpoint period in steps (default: a twentieth of the budget)",
    )
    p.add_argument(
        "--env",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="env override for training AND evaluation (changes the task), e.g. "
        "--env horizon=2; repeatable",
    )
    p.add_argument(
        "--hp",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config entry (YAML value), e.g. --hp learning_rate=1e-4 or "
        "--hp 'env_kwargs={scenario: paper-random, phi0_offset: 1.5}'; repeatable",
    )
    p.add_argument(
        "--threads",
        type=int,
        default=1,
        help="torch CPU threads (default 1: small networks gain nothing from more, and "
        "the machine is shared)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p.parse_args(argv)


def key_values(items: list[str], what: str) -> dict[str, Any]:
    import yaml

    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"{what} {item!r}: expected KEY=VALUE")
        out[key] = yaml.safe_load(value)
    return out


def read_checkpoint_state(path: Path) -> dict:
    """The checkpoint's step count and stages; a corrupt file is a ValueError naming it."""
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ValueError(
            f"--resume: checkpoint file {path} is unreadable or corrupt: {exc}"
        ) from None


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    # Cheap checks first, so that a typo is reported at once (torch takes seconds to import).
    from ship_course_env import list_scenarios

    for name, value, allowed in (
        ("algorithm", args.algo, ALGOS),
        ("scenario", args.scenario, list_scenarios()),
    ):
        if value not in allowed:
            raise ValueError(f"unknown {name} {value!r}; valid: {', '.join(allowed)}")
    # Heavy imports after the checks so that --help and typos are instant.
    import torch
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import VecNormalize

    from agents import training as T
    from ship_course_env._atomic import check_writable_dir

    if args.threads < 1:
        raise ValueError(f"--threads={args.threads}: must be >= 1")
    torch.set_num_threads(args.threads)
    algo_cls = {"ppo": PPO, "sac": SAC}
    config = T.load_config(args.algo, args.scenario, args.config)
    config.update(key_values(args.hp, "--hp"))
    task_kwargs = key_values(args.env, "--env")
    env_kwargs = dict(config.get("env_kwargs") or {})
    train_scenario = env_kwargs.pop("scenario", None) or (
        args.scenario if args.scenario.endswith("-random") else args.scenario + "-random"
    )
    T.check_choice("training scenario", train_scenario, T.list_scenarios())
    env_kwargs.update(task_kwargs)
    total = int(args.timesteps if args.timesteps is not None else float(config["n_timesteps"]))
    n_envs = int(args.n_envs if args.n_envs is not None else config.get("n_envs", 1))
    if total < 1 or n_envs < 1:
        raise ValueError(f"--timesteps={total} and --n-envs={n_envs}: both must be >= 1")
    out = Path(args.out or f"runs/{args.algo}-{T.base_scenario(args.scenario)}-s{args.seed}")
    ckpt_dir = out / "checkpoints"
    check_writable_dir(out)  # ValueError naming the folder

    # 1. Training envs: the randomized scenario, through the config's action map (a resumed run
    # keeps the map its model was trained with).
    previous = {}
    if args.resume and (ckpt_dir / "state.json").exists():
        previous = read_checkpoint_state(ckpt_dir / "state.json")
    action = previous.get("action_map") or T.wrapper_kwargs(config)
    action_map = T.ActionMap(**action)
    set_random_seed(args.seed)
    venv = T.make_vec_env(train_scenario, n_envs, args.seed, args.vec, env_kwargs, action)
    norm = T.normalize_kwargs(config)
    gamma = float(config.get("gamma", 0.99))

    # 2. A fresh model, or the last checkpoint of an interrupted run.
    state: dict[str, Any] = {
        "algo": args.algo,
        "scenario": args.scenario,
        "seed": args.seed,
        "total_timesteps": total,
        "wall_time": 0.0,
        "best_score": None,
        "action_map": action,
    }
    if args.resume:
        state_path = ckpt_dir / "state.json"
        if not state_path.exists():
            raise ValueError(f"--resume: no checkpoint in {ckpt_dir} (state.json missing)")
        state = read_checkpoint_state(state_path)
        if (state["algo"], state["scenario"]) != (args.algo, args.scenario):
            raise ValueError(f"--resume: {out} holds a {state['algo']} run on {state['scenario']}")
        # The same total as the interrupted run, unless --timesteps extends it (a curriculum
        # stage: resume with other env overrides and a larger total).
        total = int(state["total_timesteps"]) if args.timesteps is None else total
        if total < state["num_timesteps"]:
            raise ValueError(f"--timesteps={total}: the run already has {state['num_timesteps']}")
        state["total_timesteps"] = total
        if norm is not None:
            venv = VecNormalize.load(str(ckpt_dir / "last_vecnormalize.pkl"), venv)
        model = algo_cls[args.algo].load(
            str(ckpt_dir / "last_model.zip"), env=venv, tensorboard_log=str(out / "tb")
        )
        if (ckpt_dir / "last_replay_buffer.pkl").exists() and hasattr(model, "load_replay_buffer"):
            model.load_replay_buffer(str(ckpt_dir / "last_replay_buffer.pkl"))
        print(f"resuming at step {model.num_timesteps} of {total}", flush=True)
    else:
        if norm is not None:
            venv = VecNormalize(venv, gamma=gamma, **norm)
        model = algo_cls[args.algo](
            config.get("policy", "MlpPolicy"),
            venv,
            seed=args.seed,
            tensorboard_log=str(out / "tb"),
            verbose=0,
            **T.model_kwargs(config),
        )

    # Each invocation is a stage (a resumed run may train on other env overrides).
    stage = {
        "from_step": int(model.num_timesteps),
        "to_step": total,
        "train_scenario": train_scenario,
        "env_kwargs": env_kwargs,
    }
    state.setdefault("stages", []).append(stage)

    # 3. Callbacks: checkpoints and held-out evaluation (keeps best.*).
    meta = T.policy_metadata(args.algo, args.scenario, action_map, config, args.seed)
    meta.update(
        train_scenario=train_scenario,
        env_kwargs=env_kwargs,
        task_kwargs=task_kwargs,
        n_envs=n_envs,
        total_timesteps=total,
        stages=state["stages"],
    )
    started = time.time()
    prior_wall = float(state.get("wall_time", 0.0))
    checkpoint = T.ResumableCheckpoint(
        ckpt_dir, args.checkpoint_every or max(total // 20, 1), state, started, prior_wall
    )
    best = state.get("best_score")
    evaluator = T.HeldOutEval(
        out,
        args.eval_every or max(total // 10, 1),
        args.scenario,
        args.eval_episodes,
        action_map,
        meta,
        task_kwargs,
        best_score=best if best is not None else float("-inf"),
        history=state.get("eval_history", []),
        verbose=1,
        wall_clock=lambda: prior_wall + time.time() - started,
    )
    checkpoint.evaluator = evaluator

    # 4. Train to the total (a resumed run counts the steps it already has).
    remaining = total - model.num_timesteps
    if remaining > 0:
        model.learn(
            total_timesteps=remaining,
            callback=[checkpoint, evaluator],
            reset_num_timesteps=not args.resume,
            tb_log_name=args.algo,
            progress_bar=not args.no_progress,
        )
    checkpoint.save()

    # 5. Final evaluation, final policy and the run's metadata.
    final_metrics = evaluator.run()
    wall = prior_wall + time.time() - started
    meta.update(
        steps=int(model.num_timesteps),
        wall_time_s=round(wall, 1),
        final_eval=final_metrics,
        best_score=evaluator.best_score,
        eval_history=evaluator.history,
    )
    T.save_policy(model, model.get_vec_normalize_env(), out / "final", meta)
    T.atomic_write_text(out / "metadata.json", json.dumps(meta, indent=2, default=str) + "\n")
    print(
        f"done: {model.num_timesteps} steps in {wall:.0f} s; final eval: "
        + ", ".join(f"{k}={v:.4g}" for k, v in final_metrics.items()),
        flush=True,
    )
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except ValueError as exc:  # user errors: a clear message, no traceback
        print(f"train.py: error: {exc}", file=sys.stderr)
        sys.exit(2)
