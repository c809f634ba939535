"""One benchmark run: every agent on every scenario over held-out seeds, in parallel worker
processes, plus the robustness sweep; results, tables and figures in one folder.

``run_evaluation()`` is the library entry point (``evaluate.py`` only parses arguments and calls
it). Episode metrics are defined once, in :mod:`ship_course_env.metrics`; the statistics over
episodes in :mod:`shipcourse.benchmark.statistics`. Files of a run (``out_dir``):

| file                          | content                                                      |
|-------------------------------|--------------------------------------------------------------|
| ``results.json``              | ``meta``, ``episodes`` (one record per episode), ``summary``   |
|                               | (per sweep, scenario, agent, map axis and level),            |
|                               | ``margins``, ``aggregates``, ``skipped``, ``failed``         |
| ``results.csv``               | the episode records, one row each                            |
| ``summary.csv``               | the summary records, one row each (``METRIC_mean/std/ci95``) |
| ``results.md``                | the tables in Markdown                                       |
| ``trajectories_<scen>.png``   | the first seed of each scenario, every agent                 |
| ``summary.png``               | metrics per agent and scenario with 95% error bars           |
| ``map_<axis>.png``            | the robustness map: heat map of agents by levels per axis    |
| ``profile.png``               | performance profile of the normalized score                  |

The JSON and CSV files are rewritten atomically every few seconds during a run and at its end,
so an interrupted run (Ctrl-C, SIGTERM) keeps its finished episodes in valid files, with
``meta.complete = false``.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import platform
import time
from collections.abc import Iterator, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.markup import escape

import agents as agent_registry
from ship_course_env.metrics import AUTOPILOT_LAMBDA, LIMIT_TOLERANCE, TRANSIENT_FRACTION
from ship_course_env.scenarios import make_scenario
from shipcourse.util.atomic import atomic_write_text
from shipcourse.util.cli import signals_held, sigterm_as_interrupt
from shipcourse.util.locks import unique_run_dir
from shipcourse.util.progress import Progress
from shipcourse.util.provenance import git_commit, package_versions

from . import aggregates, report, runner
from .bounds import attach_regret
from .learning_gain import learning_gain
from .output import (
    SAVE_COST_FACTOR,
    SAVE_INTERVAL,
    group_summaries,
    prepare_out_dir,
    sort_episodes,
    write_results,
)
from .plan import (
    AXES,
    DT_LEVELS,
    EVAL_SEED_BASE,
    FILTERED_AGENTS,
    MAP_EXCLUDED_NOTE,
    MAP_SCENARIOS,
    MAP_SEEDS,
    MODEL_ERRORS,
    NOISE_LEVELS,
    OPT_IN_AGENTS,
    OPT_IN_NOTE,
    TUNED_AGENTS,
    Task,
    base_rows,
    in_map,
    is_stochastic,
    map_cells,
    plan,
    seeds_for,
)
from .protocol import protocol, run_version
from .runner import run_task, validate_names


@dataclass
class EvaluationResult:
    """What a run produced (the same content as ``results.json``, plus the file paths)."""

    meta: dict[str, Any]
    episodes: list[dict[str, Any]]
    summary: list[dict[str, Any]]
    skipped: list[dict[str, Any]] = field(default_factory=list)
    failed: list[dict[str, Any]] = field(default_factory=list)
    interrupted: bool = False
    paths: dict[str, Path] = field(default_factory=dict)


def default_out_dir() -> Path:
    """A new folder ``results/<UTC timestamp>-<random id>`` under the current directory, created
    here: two runs started in the same second never share one."""
    return unique_run_dir("results")


def _results(tasks: Sequence[Task], workers: int) -> Iterator[list[dict[str, Any]]]:
    """Each task's records as it finishes (in this process for ``workers <= 1``, else in a
    process pool).

    A worker process that dies (killed, out of memory) breaks the pool: the episodes not yet
    finished come back as ``failed`` with that reason instead of hanging the run.
    """
    if workers <= 1:
        for task in tasks:
            yield run_task(task)
        return
    # fork keeps agents registered at run time (tests) visible in the workers; the parent never
    # builds an agent, so no torch thread pool exists yet when it forks.
    method = "fork" if "fork" in mp.get_all_start_methods() else "spawn"
    pool = ProcessPoolExecutor(
        workers, mp_context=mp.get_context(method), initializer=runner.worker_init
    )
    futures = {pool.submit(run_task, task): task for task in tasks}  # FIFO: longest first
    try:
        for future in as_completed(futures):
            try:
                yield future.result()
            except BrokenProcessPool as exc:
                task = futures[future]
                yield [
                    {**runner.episode_head(task, ep), "kind": "failed",
                     "reason": f"worker process died: {exc}"}
                    for ep in task.episodes
                ]  # fmt: skip
    finally:
        # Also on Ctrl-C: drop the queue and stop the workers now, not after their episodes.
        processes = list(getattr(pool, "_processes", {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in processes:
            if proc.is_alive():
                proc.terminate()
        for proc in processes:
            proc.join(timeout=5)


def _episode_key(head: Mapping[str, Any]) -> tuple[Any, ...]:
    # One episode of the plan, as its records name it.
    return tuple(head.get(k) for k in ("agent", "scenario", "seed", "sweep", "axis", "level"))


def _batches(
    tasks: Sequence[Task], workers: int, ray_address: str | None
) -> Iterator[list[dict[str, Any]]]:
    """The local worker pool, or with ``ray_address`` the Ray cluster (docs/scale-out.md)."""
    if ray_address is None:
        return _results(tasks, workers)
    from .distributed import ray_results

    return ray_results(tasks, ray_address)


def nominal_copies(
    episodes: Sequence[Mapping[str, Any]], map_scenarios: Sequence[str]
) -> list[dict[str, Any]]:
    """The main episodes of the map scenarios as the nominal cell of every map axis.

    With no perturbation the map's env is the main run's env, so the main episode is the map's
    nominal point on every axis (run once, counted in each summary).
    """
    out = []
    for ep in episodes:
        if ep["sweep"] != "main" or ep["scenario"] not in map_scenarios:
            continue
        for axis in AXES:
            if axis == "dt" and not ep["scenario"].startswith("paper"):
                continue
            level = ep["perturbation"]["dt"] if axis == "dt" else 0.0
            out.append({**ep, "sweep": "robustness", "axis": axis, "level": level})
    return out


def default_agents() -> list[str]:
    """The rows of a run without ``--agents``: every registered agent but the opt-in ones, the
    tuned laws and the filtered agents."""
    registered = [a for a in agent_registry.list_agents() if a not in OPT_IN_AGENTS]
    return [*registered, *TUNED_AGENTS, *FILTERED_AGENTS]


def run_evaluation(
    agents: Sequence[str] | None = None,
    scenarios: Sequence[str] | None = None,
    seeds: int | None = None,
    *,
    dt: float | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
    robustness: bool = False,
    map_scenarios: Sequence[str] = MAP_SCENARIOS,
    map_seeds: int = MAP_SEEDS,
    policies: Mapping[str, str] | None = None,
    compare: Sequence[tuple[str, str]] | None = None,
    workers: int | None = None,
    ray_address: str | None = None,
    out_dir: str | Path | None = None,
    progress: bool = True,
    make_figures: bool = True,
    console: Console | None = None,
    command: Sequence[str] | None = None,
    save_every: float = SAVE_INTERVAL,
) -> EvaluationResult:
    """Run ``agents`` x ``scenarios`` x seeds (and the robustness map) and write the results.

    ``agents``: specs (``"zd"``, ``"zd:gamma=50"``; ``None``: every registered agent and the
    ``TUNED_AGENTS``); ``policies``: ``{name: policy file}`` agents (``--policy``), added to the
    rows. ``scenarios``: names (``None``: all). ``seeds``: per stochastic scenario (``None``:
    ``DEFAULT_SEEDS_RANDOM``; a deterministic scenario runs once). ``dt`` and ``env_kwargs``
    override the scenario of every env (e.g. ``{"horizon": 2.0}`` for a quick check).
    ``robustness``: the map on ``map_scenarios`` (noise cells over ``map_seeds`` seeds).
    ``compare``: agent pairs for the probability of improvement. ``workers``: processes
    (``None``: one per core; ``0`` or ``1``: in this process); ``ray_address``: the batches
    run as Ray tasks there instead (``"local"``: a Ray started here; :mod:`.distributed`).
    ``out_dir``: where the files go (``None``: nothing is written), rewritten every
    ``save_every`` s. Unknown names or bad overrides raise ``ValueError``; an unwritable
    ``out_dir`` raises ``OSError`` before any episode runs.
    """
    policies = dict(policies or {})
    requested = sorted({*(agents or []), *policies})  # named rows: they must run (complete)
    opt_in_skipped = list(OPT_IN_AGENTS) if agents is None else []
    agents = default_agents() if agents is None else agents
    agents = [*agents, *(p for p in policies if p not in agents)]
    agent_names, scenario_names = validate_names(agents, scenarios, extra=tuple(policies))
    map_names = [s for s in map_scenarios if s in scenario_names] if robustness else []
    if robustness:
        validate_names(agent_names, map_scenarios, extra=tuple(policies))
    base_of, base_where = base_rows(agent_names, scenario_names, policies)
    agent_names, scopes = with_base_rows(agent_names, base_of, base_where)
    kwargs = {**(env_kwargs or {}), **({"dt": dt} if dt is not None else {})}
    tasks = plan(
        agent_names,
        scenario_names,
        seeds,
        env_kwargs=kwargs,
        robustness=robustness,
        map_scenarios=map_names,
        map_seeds=map_seeds,
        policies=policies,
        scopes=scopes,
    )
    n_episodes = sum(len(t.episodes) for t in tasks)
    workers = worker_count(workers, len(tasks))
    out = prepare_out_dir(out_dir) if out_dir is not None else None
    console = console or default_console()
    meta = _meta(
        agent_names, scenario_names, seeds, kwargs, policies, map_names if robustness else None,
        map_seeds, tasks, workers, command,
    )  # fmt: skip
    meta["ray_address"] = ray_address  # None: local worker processes
    meta.update(base_specs=base_of, requested=requested, opt_in_skipped=opt_in_skipped)
    meta["base_rows"] = {spec: scopes.get(spec, scenario_names) for spec in base_where}
    meta["base_rows_added"] = list(scopes)  # rows the run added (not asked for by --agents)
    meta["map_excluded"] = [a for a in agent_names if robustness and not in_map(a)]
    run = _Run(meta, out, agent_names, scenario_names, map_names, compare, save_every)
    # The protocol this run follows (or departs from: VERSION+custom), for the leaderboard.
    custom_map = tuple(map_scenarios) != tuple(MAP_SCENARIOS)
    version = run_version(seeds, map_seeds, {**kwargs, **({"map": 1} if custom_map else {})})
    run.extras.update(protocol_version=version, protocol=protocol())
    run.execute(tasks, workers, ray_address, console, progress, n_episodes)
    return run.finish(console, make_figures, n_episodes)


def default_console() -> Console:
    """The terminal's console; 200 columns when piped to a log (rich would wrap the tables at
    80)."""
    console = Console()
    return console if console.is_terminal else Console(width=200)


def worker_count(workers: int | None, n_tasks: int) -> int:
    """The worker processes of a run: ``None`` one per core; 0 or 1 in this process. A pool
    whenever more than one worker is asked for, even for one batch: a worker that dies (an agent
    that kills its process) must not take the run with it."""
    if workers is None:
        workers = os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
        raise ValueError(f"workers={workers!r}: must be an integer >= 0")
    return max(min(workers, n_tasks), 2) if workers > 1 else workers


def with_base_rows(
    agent_names: Sequence[str],
    base_of: Mapping[str, Mapping[str, str]],
    base_where: Mapping[str, Sequence[str]],
) -> tuple[list[str], dict[str, list[str]]]:
    """The rows with every learner's base law added after the last learner, and ``{added base
    spec: the scenarios it runs on}`` (where it is a base); a base that is already a row runs
    everywhere, as asked."""
    names = list(agent_names)
    added = [spec for spec in base_where if spec not in names]
    if added:
        last = max(names.index(a) for a in base_of)
        names[last + 1 : last + 1] = added
    return names, {spec: list(base_where[spec]) for spec in added}


class _Run:
    """The records of one run as they arrive, and the files written from them."""

    def __init__(
        self,
        meta: dict[str, Any],
        out: Path | None,
        agent_names: Sequence[str],
        scenario_names: Sequence[str],
        map_names: Sequence[str],
        compare: Sequence[tuple[str, str]] | None,
        save_every: float = SAVE_INTERVAL,
    ) -> None:
        self.meta, self.out, self.save_every = meta, out, save_every
        self.agent_names, self.scenario_names, self.map_names = (
            agent_names,
            scenario_names,
            map_names,
        )
        self.compare = compare
        self.episodes: list[dict[str, Any]] = []
        self.skipped: dict[tuple[str, str], dict[str, Any]] = {}
        self.failed: list[dict[str, Any]] = []
        self.trajectories: dict[str, dict[str, dict[str, Any]]] = {}
        self.crashed: dict[str, dict[str, bool]] = {}
        self.paths: dict[str, Path] = {}
        self.extras: dict[str, Any] = {}
        self.interrupted = False
        self.start = time.perf_counter()

    def unrun(self) -> list[dict[str, Any]]:
        """What was asked for and did not run: failed episodes, and the skipped batches of the
        agents and policies named in the request (a default run's rows are not named)."""
        named = set(self.meta.get("requested") or [])
        return [*self.failed, *(e for e in self.skipped.values() if e["agent"] in named)]

    def save(self, final: bool) -> list[dict[str, Any]]:
        """The summary so far; with an output folder, the results files rewritten atomically."""
        ordered = sort_episodes(self.episodes, self.agent_names, self.scenario_names)
        summary = group_summaries(
            ordered + nominal_copies(ordered, self.map_names), self.agent_names, self.scenario_names
        )
        if final:
            self.extras["margins"] = report.margins(summary)
            self.extras["aggregates"] = aggregates.compute(ordered, self.agent_names, self.compare)
            self.extras["learning_gain"] = learning_gain(ordered)
            # Regret against the stored physical limit, for the default episodes only.
            default_episodes = [] if self.meta.get("env_overrides") else ordered
            self.extras["bounds"] = attach_regret(default_episodes)
        if self.out is not None:
            self.meta.update(
                wall_time=time.perf_counter() - self.start,
                episodes_done=len(self.episodes),
                complete=final and not self.interrupted and not self.unrun(),
                interrupted=self.interrupted,
            )
            self.paths.update(
                write_results(
                    self.out,
                    self.meta,
                    ordered,
                    summary,
                    list(self.skipped.values()),
                    self.failed,
                    extras=self.extras,
                )
            )
        return summary

    def execute(
        self,
        tasks: Sequence[Task],
        workers: int,
        ray_address: str | None,
        console: Console,
        progress: bool,
        n_episodes: int,
    ) -> None:
        """Run the batches with a progress bar, saving every few seconds; Ctrl-C (or SIGTERM)
        stops it with the finished episodes kept."""
        # The bar counts each batch's estimated work (Task.cost), so its ETA follows the
        # measured rate of the work: the batches come longest first.
        work = {_episode_key(runner.episode_head(t, ep)): t.cost / len(t.episodes)
                for t in tasks for ep in t.episodes}  # fmt: skip
        mean_work = sum(work.values()) / max(len(work), 1)
        last_save, save_cost = time.perf_counter(), 0.0
        bar = Progress(sum(work.values()), n_episodes, "episodes", progress, console)
        with bar:
            bar.phase(f"starting {len(tasks)} batches on {workers or 1} worker(s): compiling")
            try:
                with sigterm_as_interrupt():
                    for batch in _batches(tasks, workers, ray_address):
                        for res in batch:
                            _collect(
                                res, self.episodes, self.skipped, self.failed,
                                self.trajectories, self.crashed,
                            )  # fmt: skip
                        if batch:
                            res = batch[0]
                            done = sum(work.get(_episode_key(r), mean_work) for r in batch)
                            bar.phase("running batches", f"{res['agent']} {res['scenario']}")
                            bar.advance(done, len(batch))
                        # Saves are spaced by their own cost, so a large run is not slowed by them.
                        wait = max(self.save_every, SAVE_COST_FACTOR * save_cost)
                        if self.out is not None and time.perf_counter() - last_save > wait:
                            began = time.perf_counter()
                            self.save(final=False)
                            last_save = time.perf_counter()
                            save_cost = last_save - began
            except KeyboardInterrupt:
                self.interrupted = True

    def finish(self, console: Console, make_figures: bool, n_episodes: int) -> EvaluationResult:
        """The final files, the tables, then the figures."""
        meta, out = self.meta, self.out
        # A second Ctrl-C (or a signal that reaches the process group twice) must not cut the
        # last save short: the final files and the tables are written with the signals held off.
        with signals_held():
            skipped_list = list(self.skipped.values())
            summary = self.save(final=True)
            meta["wall_time"] = time.perf_counter() - self.start
            margins, aggs = self.extras["margins"], self.extras["aggregates"]
            if out is not None:
                model_based = {ep["agent"] for ep in self.episodes if ep.get("uses_model")}
                md = report.markdown(
                    summary, skipped_list, self.failed, meta["agent_descriptions"], model_based,
                    margins=margins, aggregates=aggs, meta=meta,
                    learning_gain=self.extras["learning_gain"],
                )  # fmt: skip
                atomic_write_text(out / "results.md", md)
                self.paths["md"] = out / "results.md"
            if meta.get("map_excluded"):
                console.print(escape(MAP_EXCLUDED_NOTE.format(", ".join(meta["map_excluded"]))))
            if meta.get("opt_in_skipped"):
                console.print(escape(OPT_IN_NOTE.format(", ".join(meta["opt_in_skipped"]))))
            report.print_tables(
                console, summary, skipped_list, self.failed, margins, aggs,
                learning_gain=self.extras["learning_gain"],
            )  # fmt: skip
            if self.interrupted:
                console.print(
                    f"[yellow]interrupted[/]: {len(self.episodes)} of {n_episodes} episodes kept"
                )
        # Figures last and interruptible (Ctrl-C here leaves the complete results files).
        if out is not None and make_figures and not self.interrupted:
            fig_start = time.perf_counter()
            self.paths.update(
                _figures(
                    out,
                    summary,
                    self.trajectories,
                    self.crashed,
                    meta,
                    self.agent_names,
                    self.scenario_names,
                    self.extras,
                    workers=meta["workers"],  # one process per figure, up to the workers
                )
            )
            meta["figures_time"] = time.perf_counter() - fig_start
        if out is not None:
            console.print(escape(f"results in {out}/ ({meta['wall_time']:.1f} s)"))
        return EvaluationResult(
            meta, self.episodes, summary, skipped_list, self.failed, self.interrupted, self.paths
        )


def _meta(
    agent_names: Sequence[str],
    scenario_names: Sequence[str],
    seeds: int | None,
    kwargs: Mapping[str, Any],
    policies: Mapping[str, str],
    map_names: Sequence[str] | None,
    map_seeds: int,
    tasks: Sequence[Task],
    workers: int,
    command: Sequence[str] | None,
) -> dict[str, Any]:
    """The run's ``meta`` record (what ran, on what, with which versions)."""
    made = {s: make_scenario(s, **kwargs) for s in scenario_names}
    deterministic = [s for s in scenario_names if not is_stochastic(made[s])]
    descriptions = agent_registry.describe_agents()
    return {
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "command": list(command) if command is not None else None,
        "agents": agent_names,
        "agent_descriptions": {
            a: (
                f"policy file {policies[a]}"
                if a in policies
                else _description(descriptions, agent_registry.parse_agent_spec(a)[0])
            )
            for a in agent_names
        },
        "scenarios": scenario_names,
        "seeds": {s: seeds_for(made[s], seeds) for s in scenario_names},
        "seed_base": EVAL_SEED_BASE,
        "deterministic_scenarios": deterministic,
        "deterministic_note": (
            "deterministic scenarios (no randomized parameters, no noise) give the same episode "
            "for every seed: each runs once, whatever --seeds says"
        ),
        "steps_per_episode": {s: made[s].n_steps for s in scenario_names},
        "env_overrides": kwargs,
        "robustness": _map_meta(map_names, made, map_seeds)
        if map_names is not None
        else {"enabled": False},
        "transient_fraction": TRANSIENT_FRACTION,
        "limit_tolerance": LIMIT_TOLERANCE,
        "autopilot_lambda": AUTOPILOT_LAMBDA,
        "workers": workers,
        "tasks_planned": len(tasks),
        "episodes_planned": sum(len(t.episodes) for t in tasks),
        "git_commit": git_commit(),
        "versions": package_versions(),
        "platform": platform.platform(),
        "load_average": _load_average(),
    }


def _description(descriptions: Mapping[str, str], name: str) -> str:
    # A registered agent's or wrapper's description; a plugin factory (module.path:factory) is
    # named for what it is.
    if name in descriptions:
        return descriptions[name]
    return f"plugin factory {name}" if ":" in name else ""


def _collect(
    res: dict[str, Any],
    episodes: list[dict[str, Any]],
    skipped: dict[tuple[str, str], dict[str, Any]],
    failed: list[dict[str, Any]],
    trajectories: dict[str, dict[str, dict[str, Any]]],
    crashed: dict[str, dict[str, bool]],
) -> None:
    kind = res.pop("kind")
    if kind == "episode":
        traj = res.pop("trajectory", None)
        if traj is not None:
            trajectories.setdefault(res["scenario"], {})[res["agent"]] = traj
            crashed.setdefault(res["scenario"], {})[res["agent"]] = res["crashed"]
        episodes.append(res)
    elif kind == "skipped":
        key = (res["agent"], res["scenario"])
        entry = skipped.setdefault(
            key,
            {"agent": res["agent"], "scenario": res["scenario"], "reason": res["reason"],
             "episodes": 0},
        )  # fmt: skip
        entry["episodes"] += 1
    else:
        failed.append(res)


def _map_meta(names: Sequence[str], made: Mapping[str, Any], map_seeds: int) -> dict[str, Any]:
    axes: dict[str, dict[str, list[float]]] = {}
    for name in names:
        cells = map_cells(made[name], name)
        for axis in AXES:
            levels = sorted({lvl for ax, lvl, _, _ in cells if ax == axis})
            if axis == "dt" and name.startswith("paper"):
                levels = list(DT_LEVELS)
            if levels:
                axes.setdefault(name, {})[axis] = levels
    return {
        "enabled": True,
        "scenarios": list(names),
        "axes": axes,
        "model_errors": list(MODEL_ERRORS),
        "noise_levels": list(NOISE_LEVELS),
        "noise_note": "yaw and yaw-rate noise std = level x the scenario's heading and rate scales",
        "seeds_stochastic_cells": map_seeds,
        "nominal_from_main": "the level-0 cell of every axis is the main sweep's episode",
    }


def _load_average() -> list[float] | None:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def _figures(
    out: Path,
    summary: list[dict[str, Any]],
    trajectories: Mapping[str, Any],
    crashed: Mapping[str, Any],
    meta: Mapping[str, Any],
    agent_names: Sequence[str],
    scenario_names: Sequence[str],
    extras: Mapping[str, Any],
    workers: int = 1,
) -> dict[str, Path]:
    """Every figure of the run; drawn by ``workers`` processes (each PNG is independent)."""
    # matplotlib only now: the workers are forked without it and the run starts sooner
    from . import figures

    jobs: list[tuple[str, Any, tuple[Any, ...]]] = []
    for scenario in scenario_names:
        if scenario in trajectories:
            jobs.append((
                f"figure_{scenario}", figures.trajectory_figure,
                (out / f"trajectories_{scenario}.png", scenario, trajectories[scenario],
                 crashed[scenario], meta["seeds"][scenario][0], agent_names),
            ))  # fmt: skip
    if any(s["sweep"] == "main" for s in summary):
        args = (out / "summary.png", summary, agent_names, scenario_names)
        jobs.append(("figure_summary", figures.summary_figure, args))
    for axis in AXES:
        if any(s["sweep"] == "robustness" and s["axis"] == axis for s in summary):
            args = (out / f"map_{axis}.png", summary, agent_names, axis)
            jobs.append((f"figure_map_{axis}", figures.map_figure, args))
    profile = extras.get("aggregates", {}).get("profile")
    if profile:
        jobs.append(("figure_profile", figures.profile_figure, (out / "profile.png", profile)))
    paths: dict[str, Path] = {}
    if workers <= 1 or len(jobs) < 2 or "fork" not in mp.get_all_start_methods():
        for key, fn, args in jobs:
            paths[key] = fn(*args)
        return {k: v for k, v in paths.items() if v is not None}
    with ProcessPoolExecutor(min(workers, len(jobs)), mp_context=mp.get_context("fork")) as pool:
        futures = {key: pool.submit(fn, *args) for key, fn, args in jobs}
        for key, future in futures.items():
            paths[key] = future.result()
    return {k: v for k, v in paths.items() if v is not None}
