"""Results on disk: ``results.json`` (episodes, summary, skipped, failed, metadata),
``results.csv`` (one row per episode) and ``summary.csv`` (one row per agent, scenario, sweep and
model error), each written atomically (``shipcourse.util.atomic``: a temporary file in the same
folder, synced and renamed over the old one), so a killed run leaves a complete file, never half
of one.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ship_course_env.metrics import EPISODE_METRICS
from shipcourse.util.atomic import atomic_write_text, check_writable_dir
from shipcourse.util.csv_text import csv_text

from .statistics import SUMMARY_METRICS, mean_std_ci, summarize

#: Seconds between the periodic rewrites of the results files during a run (``--save-every``).
SAVE_INTERVAL = 15.0
#: ... or this many times the last save's duration, whichever is longer: a save of a large run
#: takes seconds of the parent process, which shares the cores with the workers (at 20 the
#: saves take at most ~5 % of them; the final files are written at the end, also on Ctrl-C).
SAVE_COST_FACTOR = 20.0

#: Per-episode numbers of a safety-filtered agent (``safe:SPEC``, agents/safety.py), recorded
#: as keys of their own in its episode records and summaries.
FILTER_KEYS = ("intervention_rate", "mean_modification")

#: Episode columns of ``results.csv``, in order.
#: The results contract's ``perturbation`` of each episode, flattened for the CSV.
PERTURBATION_COLUMNS = (
    "model_error_phi0",
    "model_error_phi1",
    "model_error_phi2",
    "action_delay",
    "yaw_noise_std",
    "yaw_rate_noise_std",
    "dt",
)
EPISODE_COLUMNS = (
    "agent", "scenario", "seed", "sweep", "model_error", "axis", "level",
    *EPISODE_METRICS, *PERTURBATION_COLUMNS, *FILTER_KEYS,
)  # fmt: skip
#: A summary record per sweep, scenario, agent and map cell (axis and level; "" and 0 in main).
GROUP_KEYS = ("sweep", "scenario", "agent", "axis", "level")


def prepare_out_dir(path: str | Path) -> Path:
    """Create ``path`` and check that files can be written there; ``OSError`` says why not."""
    try:
        return check_writable_dir(path)
    except ValueError as exc:  # an I/O problem, not bad usage: callers tell them apart
        raise OSError(str(exc)) from None


def clean(value: Any) -> Any:
    """JSON-safe copy: non-finite floats become ``None`` (no NaN or inf ever leaves)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {str(k): clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [clean(v) for v in value]
    if hasattr(value, "item") and callable(value.item):  # numpy scalars
        return clean(value.item())
    return value


def group_summaries(
    episodes: Sequence[Mapping[str, Any]],
    agent_order: Sequence[str] = (),
    scenario_order: Sequence[str] = (),
) -> list[dict[str, Any]]:
    """One summary record per (sweep, scenario, agent, axis, level), in a stable order; the
    record also carries the group's ``model_error`` (the uniform error, ``None`` if mixed)."""
    groups: dict[tuple[Any, ...], list[Mapping[str, Any]]] = {}
    for ep in episodes:
        groups.setdefault(tuple(_group_value(ep, k) for k in GROUP_KEYS), []).append(ep)

    def order(key: tuple[Any, ...]) -> tuple[Any, ...]:
        sweep, scenario, agent, axis, level = key
        return (
            sweep != "main",
            _index(scenario_order, scenario),
            scenario,
            axis or "",
            _index(agent_order, agent),
            agent,
            level if level is not None else 0.0,
        )

    return [
        {
            **dict(zip(GROUP_KEYS, key)),
            "model_error": groups[key][0].get("model_error"),
            # a learned row's base law (agents.residual.ResidualLaw.base_spec)
            **{k: groups[key][0][k] for k in ("base_spec",) if k in groups[key][0]},
            **summarize(groups[key]),
            # the map's cell statistic: RMSE over the episodes that did not crash
            "rmse_survivors": mean_std_ci(ep["rmse"] for ep in groups[key] if not ep["crashed"]),
            # a safety-filtered agent's intervention rate and mean modification (safe:SPEC)
            **{
                k: mean_std_ci(ep[k] for ep in groups[key])
                for k in FILTER_KEYS
                if all(k in ep for ep in groups[key])
            },
        }
        for key in sorted(groups, key=order)
    ]


def _group_value(ep: Mapping[str, Any], key: str) -> Any:
    value = ep.get(key)
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _index(seq: Sequence[str], item: str) -> int:
    return seq.index(item) if item in seq else len(seq)


def sort_episodes(
    episodes: Sequence[Mapping[str, Any]], agent_order: Sequence[str], scenario_order: Sequence[str]
) -> list[Mapping[str, Any]]:
    """Episodes ordered by sweep, scenario, map axis, agent, level and seed."""
    return sorted(
        episodes,
        key=lambda ep: (
            ep["sweep"] != "main",
            _index(scenario_order, ep["scenario"]),
            ep.get("axis") or "",
            _index(agent_order, ep["agent"]),
            ep.get("level") or 0.0,
            ep["seed"],
        ),
    )


def flat_summary(record: Mapping[str, Any]) -> dict[str, Any]:
    """A summary record as one CSV row: ``METRIC_mean``, ``METRIC_std``, ``METRIC_ci95``."""
    row: dict[str, Any] = {k: record[k] for k in GROUP_KEYS}
    row["model_error"] = record.get("model_error")
    row["episodes"] = record["episodes"]
    row["crash_rate"] = record["crash_rate"]
    row["crash_rate_ci95_low"], row["crash_rate_ci95_high"] = record["crash_rate_ci95"]
    for key in (*SUMMARY_METRICS, "rmse_survivors"):
        for stat in ("mean", "std", "ci95"):
            row[f"{key}_{stat}"] = record[key][stat]
    for key in FILTER_KEYS:  # empty for agents without the safety filter
        for stat in ("mean", "std", "ci95"):
            row[f"{key}_{stat}"] = record[key][stat] if key in record else None
    return row


def _csv_text(rows: Sequence[Mapping[str, Any]], columns: Sequence[str]) -> str:
    # The csv module's default dialect (CRLF); NaN and inf as empty fields, like None.
    cleaned = [clean(dict(row)) for row in rows]
    return csv_text(cleaned, columns, line_end="\r\n", ignore_extra=True)


def _flat_perturbation(p: Mapping[str, Any] | None) -> dict[str, Any]:
    if not p:
        return {}
    phi0, phi1, phi2 = p["model_error"]
    flat = {"model_error_phi0": phi0, "model_error_phi1": phi1, "model_error_phi2": phi2}
    flat.update({k: p[k] for k in PERTURBATION_COLUMNS[3:]})
    return flat


def write_results(
    out_dir: Path,
    meta: Mapping[str, Any],
    episodes: Sequence[Mapping[str, Any]],
    summary: Sequence[Mapping[str, Any]],
    skipped: Sequence[Mapping[str, Any]],
    failed: Sequence[Mapping[str, Any]],
    extras: Mapping[str, Any] | None = None,
) -> dict[str, Path]:
    """Write ``results.json``, ``results.csv`` and ``summary.csv`` atomically; return the paths.

    ``extras`` (the margins and aggregates of a finished run) become top-level JSON keys."""
    records = [{k: v for k, v in ep.items() if k != "trajectory"} for ep in episodes]
    rows = [{**ep, **_flat_perturbation(ep.get("perturbation"))} for ep in records]
    document = clean(
        {
            "meta": dict(meta),
            "episodes": records,
            "summary": list(summary),
            **dict(extras or {}),
            "skipped": list(skipped),
            "failed": list(failed),
        }
    )
    paths = {
        "json": out_dir / "results.json",
        "csv": out_dir / "results.csv",
        "summary_csv": out_dir / "summary.csv",
    }
    # Compact: json's C encoder (an indent forces the pure-Python one, ~10x slower on a default
    # run's 3,500 episodes, and the parent rewrites the file during the run).
    text = json.dumps(document, allow_nan=False, separators=(",", ":"))
    atomic_write_text(paths["json"], text + "\n")
    atomic_write_text(paths["csv"], _csv_text(rows, EPISODE_COLUMNS))
    rows = [flat_summary(s) for s in summary]
    columns = list(rows[0]) if rows else [*GROUP_KEYS, "episodes", "crash_rate"]
    atomic_write_text(paths["summary_csv"], _csv_text(rows, columns))
    return paths
