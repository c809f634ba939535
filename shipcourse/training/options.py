"""``train.py``'s options: one parser for a single run, a sweep and a search.

A call is a sweep (or, with ``--tune``, a search) when it names any of :data:`SWEEP_FLAGS`; then
``--algo`` and ``--scenario`` are optional. The parser is built for the kind of call
(:func:`build_parser`), never changed after it is built.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from shipcourse.util.cli import Parser, choice_of, int_at_least, key_value_text
from shipcourse.util.cluster import add_ray_timeout_option

from .config import ALGOS, MAX_ENVS, MAX_TIMESTEPS, VEC_KINDS

#: The options that make a ``train.py`` call a sweep (or a search) instead of one run.
SWEEP_FLAGS = ("--algos", "--scenarios", "--seeds", "--ray-address", "--tune")


def is_sweep(argv: Sequence[str]) -> bool:
    """True when ``argv`` asks for a sweep or a search (``--flag`` or ``--flag=value``)."""
    return any(a.split("=", 1)[0] in SWEEP_FLAGS for a in argv)


EPILOG = """outputs in --out DIR:
  best.zip / best.json                           best held-out policy (what models/ ships;
                                                 pickle-free, see docs/security.md)
  final.zip / final.json / ...                   the policy at the end of training
  metadata.json                                  run metadata and final evaluation metrics
  checkpoints/                                   last checkpoint (model, replay buffer, stats,
                                                 generators, envs, step count) for --resume
  tb/                                            TensorBoard logs (tensorboard --logdir DIR/tb)
"""


def build_parser(sweep: bool = False) -> argparse.ArgumentParser:
    """``train.py``'s argument parser (its ``--help`` documents every option).

    ``sweep=True``: the parser of a sweep or a search, where ``--algo`` and ``--scenario`` are
    optional (``--algos`` and ``--scenarios`` list them).
    """
    from ship_course_env import list_scenarios

    p = Parser(
        prog="train.py",
        description="Train a PPO or SAC policy for ShipCourse-v0 (stable-baselines3, RL Zoo-format configs).",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--algo",
        required=not sweep,
        type=choice_of("algorithm", ALGOS),
        help="learning algorithm: ppo or sac",
    )
    p.add_argument(
        "--scenario",
        required=not sweep,
        type=choice_of("scenario", list_scenarios),
        help="scenario to learn (see ship_course_env.list_scenarios()); training uses "
        "its randomized variant NAME-random unless the config says otherwise, "
        "evaluation uses held-out seeds of NAME and NAME-random",
    )
    p.add_argument(
        "--timesteps",
        type=int_at_least(1, MAX_TIMESTEPS),
        default=None,
        help="total environment steps (default: n_timesteps of the config block)",
    )
    p.add_argument(
        "--seed",
        type=int_at_least(0, 2**32 - 1),
        default=0,
        help="seed of torch, the model and the training envs (env i gets seed+i)",
    )
    p.add_argument(
        "--n-envs",
        type=int_at_least(1, MAX_ENVS),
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
        "--out",
        default=None,
        help="output directory (default: a new folder runs/ALGO-SCENARIO-sSEED-<UTC time>-<id>); "
        "a folder that already holds a run is refused unless --resume or --overwrite",
    )
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="start a new run in an --out folder that already holds one (its files are replaced)",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in --out from its last checkpoint (model, SAC replay buffer, "
        "normalization stats, random generators, envs mid-episode, step count: the run then "
        "continues as if uninterrupted) to the same total timesteps; with --timesteps, to "
        "that new total (e.g. a curriculum stage with other --hp env_kwargs)",
    )
    p.add_argument(
        "--vec",
        default="dummy",
        type=choice_of("vector env", VEC_KINDS),
        help="vector env: dummy (one process), subproc (one process per env) or "
        "native (the batched ship_course_env.vector_env, when available)",
    )
    p.add_argument(
        "--eval-every",
        type=int_at_least(1, MAX_TIMESTEPS),
        default=None,
        help="held-out evaluation period in steps (default: a tenth of the budget; PPO: rounded "
        "to whole rollouts, n_steps x n_envs, and run between them)",
    )
    p.add_argument(
        "--eval-episodes",
        type=int_at_least(1, 10_000),
        default=3,
        help="held-out randomized seeds per evaluation (plus the canonical episode)",
    )
    p.add_argument(
        "--checkpoint-every",
        type=int_at_least(1, MAX_TIMESTEPS),
        default=None,
        help="checkpoint period in steps (default: a twentieth of the budget)",
    )
    p.add_argument(
        "--env",
        action="append",
        default=[],
        type=key_value_text,
        metavar="KEY=VALUE",
        help="env override for training AND evaluation (changes the task), e.g. "
        "--env horizon=2; repeatable",
    )
    p.add_argument(
        "--hp",
        action="append",
        default=[],
        type=key_value_text,
        metavar="KEY=VALUE",
        help="override a config entry (YAML value), e.g. --hp learning_rate=1e-4 or "
        "--hp 'env_kwargs={scenario: paper-random, phi0_offset: 1.5}'; repeatable",
    )
    p.add_argument(
        "--threads",
        type=int_at_least(1, 1024),
        default=1,
        help="torch CPU threads (default 1: small networks gain nothing from more, and "
        "the machine is shared)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_sweep_arguments(p)
    return p


def add_sweep_arguments(parser: argparse.ArgumentParser) -> None:
    """The sweep and search options of ``train.py`` (any of them turns a call into a sweep)."""
    g = parser.add_argument_group(
        "sweeps and searches on Ray (docs/scale-out.md; any of these options makes a sweep)"
    )
    g.add_argument("--algos", nargs="+", metavar="ALGO", help="algorithms of a sweep")
    g.add_argument("--scenarios", nargs="+", metavar="NAME", help="scenarios of a sweep")
    g.add_argument(
        "--seeds",
        nargs="+",
        metavar="SEED",
        help="seeds of a sweep: integers or inclusive ranges, e.g. --seeds 0 1 2 or --seeds 0-49",
    )
    g.add_argument(
        "--ray-address",
        metavar="ADDRESS",
        help="join this Ray cluster (host:port of `ray start --head`, or 'auto'); "
        "default: start Ray locally on this machine's cores",
    )
    add_ray_timeout_option(g)
    g.add_argument(
        "--tune",
        type=int,
        metavar="N",
        help="hyperparameter search instead of a sweep: N trials of Ray Tune (Optuna TPE, ASHA "
        "on the held-out evaluation) over the config's search_space; writes OUT/best.yml",
    )
    g.add_argument(
        "--cpus-per-run",
        type=float,
        default=1.0,
        metavar="N",
        help="Ray CPUs reserved per run or trial (default 1; with --threads K use K)",
    )
