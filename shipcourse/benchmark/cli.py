"""Command line of ``evaluate.py`` (also ``python -m shipcourse.benchmark``).

Exit codes: 0 done, 1 output folder not writable, some episodes failed (an agent or the env
raised, or a worker died: listed under ``failed`` in results.json), an agent or policy named in
``--agents`` or ``--policy`` could not run (``skipped``, each named on stderr; results.json then
says ``complete: false``) or the paper reproduction failed, 2 bad usage (unknown agent or scenario, bad value), 130 interrupted (finished episodes
are saved).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import agents
import ship_course_env
from shipcourse.util.cli import Parser, int_at_least, one_line, positive_float, report
from shipcourse.util.cluster import add_ray_timeout_option, check_ray_address
from shipcourse.util.locks import claim_output_dir

from .output import SAVE_COST_FACTOR, SAVE_INTERVAL, prepare_out_dir
from .plan import (
    DEFAULT_SEEDS_RANDOM,
    DT_LEVELS,
    EVAL_SEED_BASE,
    FILTERED_AGENTS,
    MAP_SCENARIOS,
    MAP_SEEDS,
    MODEL_ERRORS,
    OPT_IN_AGENTS,
    TUNED_AGENTS,
)
from .policies import parse_policy_args

#: Most held-out seeds per scenario (``--seeds``) and worker processes (``--workers``): far
#: above any useful run, low enough that planning the episodes fits in memory.
MAX_SEEDS = 1000
MAX_WORKERS = 256
#: A folder holding one of these holds a run's results (refused unless ``--overwrite``).
RESULT_FILES = ("results.json", "results.csv", "summary.csv")
#: Where ``--reproduce-paper`` writes without ``--out`` (the default of
#: :func:`shipcourse.paper.reproduce`).
PAPER_OUT = "results/paper"


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (its ``--help`` documents every option)."""
    # "%%": argparse %-formats help strings.
    errors = ", ".join(f"{100 * e:+g}%%" for e in MODEL_ERRORS)
    parser = Parser(
        prog="evaluate.py",
        description="ShipCourse benchmark: every agent on every scenario over held-out seeds "
        f"(from {EVAL_SEED_BASE} up, disjoint from training), in parallel worker processes. "
        "Prints a table and writes results.json, results.csv, summary.csv, results.md and "
        "figures to --out.",
        epilog="Exit codes: 0 done, 1 output not writable, some episodes failed or a named agent "
        "or policy could not run (listed in results.json), 2 bad usage, 130 interrupted (finished episodes are kept in valid "
        "results files).",
    )
    parser.add_argument(
        "--agents",
        nargs="+",
        metavar="SPEC",
        help="agent specs to run, NAME or NAME:key=value,... (e.g. zd zd:gamma=50 "
        "azg-sinh:gamma=50); the spec is the row name in every output (default: every "
        f"registered agent: {', '.join(agents.list_agents()) or 'none registered'}, and the "
        f"tuned baselines {', '.join(TUNED_AGENTS)}, the filtered {', '.join(FILTERED_AGENTS)}; "
        f"{', '.join(OPT_IN_AGENTS)} only when named: a QP a step)",
    )
    parser.add_argument(
        "--policy",
        action="append",
        default=[],
        metavar="NAME=PATH",
        help="also run a policy file as agent NAME (repeatable): a project policy (.zip with "
        "its .json), a plain stable-baselines3 or RL Zoo .zip (identity action map, no "
        "normalization), or a directory (every .zip in it, named NAME/STEM)",
    )
    parser.add_argument(
        "--compare",
        nargs=2,
        action="append",
        metavar=("X", "Y"),
        help="agents for the probability of improvement P(X > Y) (repeatable; default: the "
        "pairs of ppo, sac, zd, zd:gamma=50 that run)",
    )
    parser.add_argument(
        "--scenarios",
        nargs="+",
        metavar="NAME",
        help=f"scenarios to run (default: all: {', '.join(ship_course_env.list_scenarios())})",
    )
    parser.add_argument(
        "--seeds",
        type=int_at_least(1, MAX_SEEDS),
        metavar="N",
        help=f"held-out seeds per scenario with randomness (NAME-random, waves, wind, noise; "
        f"default {DEFAULT_SEEDS_RANDOM}); a deterministic scenario runs once whatever N is "
        "(every seed gives the same episode)",
    )
    parser.add_argument(
        "--dt",
        type=positive_float,
        metavar="SECONDS",
        help="control step of every env (default: each scenario's own, 1 ms on the paper case); "
        "the horizon stays the same",
    )
    parser.add_argument(
        "--horizon",
        type=positive_float,
        metavar="SECONDS",
        help="shorten (or lengthen) every episode, e.g. for a quick smoke run (default: each "
        "scenario's own)",
    )
    parser.add_argument(
        "--workers",
        type=int_at_least(0, MAX_WORKERS),
        metavar="N",
        help="worker processes (default: one per core; 0 or 1 runs in this process)",
    )
    parser.add_argument(
        "--ray-address",
        metavar="ADDRESS",
        help="run the batches as Ray tasks on this cluster (host:port of `ray start --head`, "
        "'auto', or 'local' for a Ray started here) instead of --workers processes; the same "
        "results files (docs/scale-out.md)",
    )
    add_ray_timeout_option(parser)
    parser.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="folder for this run's files (default: a new folder results/<UTC time>-<id>); a "
        "folder that already holds results is refused unless --overwrite, and a folder in use "
        "by another run is always refused",
    )
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace the results already in --out",
    )
    parser.add_argument(
        "--save-every",
        type=positive_float,
        default=SAVE_INTERVAL,
        metavar="SECONDS",
        help="rewrite the results files every SECONDS during the run (at least "
        f"{SAVE_COST_FACTOR:g}x the last save's own time), so an interrupted run keeps its "
        f"finished episodes (default {SAVE_INTERVAL:g})",
    )
    parser.add_argument(
        "--robustness",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="the robustness map on the canonical "
        f"{' and '.join(MAP_SCENARIOS)} scenarios, each axis alone: phi0 error, drift (phi1, "
        f"phi2) error and both at {errors}; a command delay (1-20 ms on the paper case, "
        "0.1-2 s on the ships); sensor noise (0.1-10%% of the heading and rate scales, "
        f"{MAP_SEEDS} seeds a cell); dt "
        f"{', '.join(f'{1000 * d:g}' for d in DT_LEVELS)} ms on the paper case. Default: on "
        "when --scenarios is not given",
    )
    parser.add_argument(
        "--figures",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="write the PNG figures (default: on)",
    )
    parser.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="show the progress bar (default: on)",
    )
    parser.add_argument(
        "--reproduce-paper",
        action="store_true",
        help="instead of the benchmark, regenerate the paper's Figs. 2-5, the overlay, the "
        "dt-convergence table and the claims table (shipcourse.paper.reproduce) into --out "
        f"(default: {PAPER_OUT}); the other options do not apply",
    )
    return parser


def _reproduce_paper(out: Path | None) -> int:
    # Imported here: the paper reproduction (scipy's solvers, matplotlib) is only needed for
    # this flag.
    from shipcourse import paper

    target = Path(PAPER_OUT) if out is None else out
    try:
        prepare_out_dir(target)
        paper.reproduce(target)
    except (OSError, ValueError) as exc:
        print(f"evaluate.py: error: {exc}", file=sys.stderr)
        return 1
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.reproduce_paper:
        return _reproduce_paper(args.out)
    robustness = args.robustness if args.robustness is not None else args.scenarios is None
    env_kwargs = {"horizon": args.horizon} if args.horizon is not None else {}
    command = ["evaluate.py", *(sys.argv[1:] if argv is None else argv)]
    # Imported here: the run pulls in the worker pool and rich, which --help does not need.
    from .run import default_out_dir, run_evaluation
    from .runner import check_law_values, validate_names

    try:
        policies = parse_policy_args(args.policy)
        # Typos end here, before a run folder exists (run_evaluation checks again).
        chosen, scenarios = validate_names(args.agents, args.scenarios, extra=tuple(policies))
        if args.agents is not None:  # the given specs' values, on every scenario they run on
            check_law_values([a for a in chosen if a not in policies], scenarios)
        check_ray_address(args.ray_address, args.ray_timeout)  # also before a folder exists
        out = prepare_out_dir(args.out) if args.out is not None else default_out_dir()
        # Held for the whole run: a second run into the same folder is refused at once.
        lock = claim_output_dir(out, RESULT_FILES, overwrite=args.overwrite)
    except ValueError as exc:
        return report(parser.prog, exc)
    except OSError as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return 1
    try:
        with lock:
            result = run_evaluation(
                args.agents,
                args.scenarios,
                args.seeds,
                dt=args.dt,
                env_kwargs=env_kwargs,
                robustness=robustness,
                policies=policies,
                compare=[tuple(p) for p in args.compare] if args.compare else None,
                workers=args.workers,
                ray_address=args.ray_address,
                out_dir=out,
                progress=args.progress,
                make_figures=args.figures,
                command=command,
                save_every=args.save_every,
            )
    except ValueError as exc:
        return report(parser.prog, exc)
    except OSError as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        # Only outside the run's own handling (while starting up or drawing the figures): the
        # results files, if any, are complete.
        print(f"{parser.prog}: interrupted", file=sys.stderr)
        return 130
    if result.interrupted:
        return 130
    # Exit 0 only when everything asked for ran: a named agent or policy that was skipped (a
    # bad parameter, a missing or refused file) is a failure a script must see.
    named = set(result.meta.get("requested") or [])
    unrun = [entry for entry in result.skipped if entry["agent"] in named]
    for entry in unrun:
        print(
            f"{parser.prog}: error: {entry['agent']} did not run on {entry['scenario']}: "
            f"{one_line(entry['reason'])}",
            file=sys.stderr,
        )
    return 1 if result.failed or unrun else 0
