"""The run plan shared by a sweep and a search: which single runs, and their ``train.py`` options.

A sweep runs every algo x scenario x seed (:func:`sweep_runs`); a search runs one algo on one
scenario with one seed (:func:`search_run`) many times with sampled hyperparameters. Either way a
run is exactly a single ``train.py`` run whose arguments :func:`run_argv` writes, with the
calling command's own options passed on unchanged.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from .config import ALGOS, check_choice

#: Options of one run that a sweep or a search passes on to every run unchanged: (attribute, flag).
PASSED_ON = (
    ("timesteps", "--timesteps"),
    ("n_envs", "--n-envs"),
    ("config", "--config"),
    ("vec", "--vec"),
    ("eval_every", "--eval-every"),
    ("eval_episodes", "--eval-episodes"),
    ("checkpoint_every", "--checkpoint-every"),
    ("threads", "--threads"),
)


def evaluation_period(requested: int | None, default: int, rollout: int = 0) -> int:
    """Steps between held-out evaluations: ``requested`` (else ``default``), rounded to a whole
    number of rollouts of ``rollout`` steps for an on-policy learner (its policy changes only
    between rollouts: an evaluation in the middle of one would see the previous evaluation's
    model)."""
    every = int(requested or default)
    if rollout > 0:
        every = max(1, round(every / rollout)) * rollout
    return every


def default_evaluation_period(total: int) -> int:
    """A tenth of the budget (at least one step)."""
    return max(total // 10, 1)


@dataclass(frozen=True)
class Run:
    """One single run of a sweep or a search: what it trains and where (``dir``: ``None`` when
    the caller gives each run its own folder, as a search's trials do)."""

    algo: str
    scenario: str
    seed: int
    dir: Path | None

    @property
    def name(self) -> str:
        return (
            self.dir.name if self.dir is not None else f"{self.algo}-{self.scenario}-s{self.seed}"
        )


#: Largest seed (numpy's seeding takes 32 bits) and most seeds of one sweep.
MAX_SEED = 2**32 - 1
MAX_SWEEP_SEEDS = 1000


def parse_seeds(items: Sequence[str]) -> list[int]:
    """``["0", "3-5"]`` -> ``[0, 3, 4, 5]`` (order kept, duplicates dropped)."""
    seeds: list[int] = []
    for item in items:
        low, sep, high = item.partition("-")
        try:
            values = range(int(low), int(high) + 1) if sep else [int(item)]
        except ValueError:
            raise ValueError(
                f"--seeds {item!r}: expected an integer >= 0 or a range LOW-HIGH"
            ) from None
        # values[0] and values[-1], not min() and max(): those walk a range one by one (6 s for
        # --seeds 0-99999999 before the count check below refused it).
        if not values or values[0] < 0 or values[-1] > MAX_SEED:
            raise ValueError(
                f"--seeds {item!r}: seeds are integers in [0, {MAX_SEED}], ranges LOW-HIGH with "
                "LOW <= HIGH"
            )
        if len(seeds) + len(values) > MAX_SWEEP_SEEDS:  # before the list is built
            raise ValueError(f"--seeds {item!r}: a sweep runs at most {MAX_SWEEP_SEEDS} seeds")
        seeds.extend(s for s in values if s not in seeds)
    return seeds


def _targets(args: argparse.Namespace) -> tuple[list[str], list[str], list[int]]:
    """The algorithms, scenarios and seeds a sweep or search names, each checked."""
    from ship_course_env import list_scenarios

    algos = list(dict.fromkeys(args.algos or ([args.algo] if args.algo else [])))
    scenarios = list(dict.fromkeys(args.scenarios or ([args.scenario] if args.scenario else [])))
    seeds = parse_seeds(args.seeds) if args.seeds else [args.seed]
    if not algos or not scenarios:
        raise ValueError("a sweep needs --algos (or --algo) and --scenarios (or --scenario)")
    for algo in algos:
        check_choice("algorithm", algo, ALGOS)
    for scenario in scenarios:
        check_choice("scenario", scenario, list_scenarios())
    if not 0 < args.cpus_per_run <= 1024:  # also NaN and inf
        raise ValueError(f"--cpus-per-run={args.cpus_per_run}: must be > 0 and <= 1024")
    return algos, scenarios, seeds


def resolved_config(args: argparse.Namespace) -> str | None:
    """``--config`` as an absolute path: a worker on another node (or Tune's trial folder) has
    another working directory."""
    return str(Path(args.config).resolve()) if args.config else None


def sweep_runs(args: argparse.Namespace, default_out: str) -> tuple[list[Run], Path]:
    """The runs of a sweep (algo-major, then scenario, then seed) and its output folder."""
    algos, scenarios, seeds = _targets(args)
    if args.resume:
        raise ValueError("--resume: a sweep resumes its interrupted runs by itself (rerun it)")
    out = Path(args.out or default_out).resolve()
    runs = [Run(a, s, k, out / f"{a}-{s}-s{k}") for a in algos for s in scenarios for k in seeds]
    return runs, out


def search_run(args: argparse.Namespace) -> Run:
    """The one algo, scenario and seed a search tunes (each trial gets its own folder)."""
    algos, scenarios, seeds = _targets(args)
    if len(algos) != 1 or len(scenarios) != 1 or len(seeds) != 1:
        raise ValueError("--tune searches one algorithm on one scenario with one seed")
    if args.resume:
        raise ValueError("--resume does not apply to --tune (each trial is a new run)")
    return Run(algos[0], scenarios[0], seeds[0], None)


def run_argv(
    args: argparse.Namespace, run: Run, resume: bool, *, pass_config: bool = True
) -> list[str]:
    """The single-run ``train.py`` arguments of ``run``: the calling command's options passed on
    (``--config`` made absolute; left out with ``pass_config=False``, for a caller that writes
    each run's own), and ``--out`` when the run has a folder."""
    argv = ["--algo", run.algo, "--scenario", run.scenario, "--seed", str(run.seed)]
    if run.dir is not None:
        argv += ["--out", str(run.dir)]
    argv.append("--no-progress")
    passed = {**vars(args), "config": resolved_config(args) if pass_config else None}
    for attr, flag in PASSED_ON:
        value = passed.get(attr)
        if value is not None:
            argv += [flag, str(value)]
    for item in args.env:
        argv += ["--env", item]
    for item in args.hp:
        argv += ["--hp", item]
    return [*argv, "--resume"] if resume else argv
