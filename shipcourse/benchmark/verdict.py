"""The verdict page: when does a learned controller beat the model-based laws? From one run.

    python -m shipcourse.benchmark.verdict results/default/results.json --out docs/verdict.md \\
        --readme README.md
    python -m shipcourse.benchmark.verdict results/x/results.json --versus mariner-slowdown-random

Per scenario family and map axis of one benchmark run (its ``results.json``): the best learned
row, its base law, the best scripted row and the physical limit, with the paired comparisons

* learning gain: the best learned row against its own base law (``learning_gain`` of the run);
* learned against scripted: the best learned row against the best scripted row on the same seeds
  (:func:`shipcourse.benchmark.learning_gain.compare_cell`: RMSE ratio, crash-rate difference,
  95 % paired bootstrap intervals);
* regret: each episode's RMSE over the least RMSE any controller can reach on it (the records'
  ``bound_rmse`` and ``regret``, from the stored bounds: :mod:`shipcourse.benchmark.bounds`).

Rows are told apart by what they are, not by name: learned rows are the episodes of trained
policies (``learned`` in the records, set by the agent classes); every other row, any scripted
law the registry holds (``lqg``, ``mpc`` included once registered), is a scripted candidate.
"Best" is the lowest crash rate, then the lowest mean RMSE. The page says in words where learning
is significantly better, where it ties and where it loses; ``--readme`` rewrites the README block
between ``<!-- verdict:start -->`` and ``<!-- verdict:end -->`` with the short answer.
``--versus SCENARIO`` prints every learned row against every scripted row of one scenario instead
(:func:`versus_all`).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from shipcourse.util.atomic import atomic_write_text

from .headline import replace_block, source_note
from .learning_gain import cell_key, cell_name, compare_cell, interval_text, outcome

COMMAND = (
    "python -m shipcourse.benchmark.verdict results/default/results.json --out docs/verdict.md "
    "--readme README.md"
)
START, END = "<!-- verdict:start -->", "<!-- verdict:end -->"
WORDS = {
    "better": "learning is significantly better",
    "tie": "a tie",
    "worse": "learning is significantly worse",
    "mixed": "mixed (one measure better, the other worse)",
}

Cell = tuple[str, str, str, float]


def _by_cell(episodes: Sequence[Mapping[str, Any]]) -> dict[Cell, dict[str, dict[int, Any]]]:
    out: dict[Cell, dict[str, dict[int, Any]]] = {}
    for ep in episodes:
        out.setdefault(cell_key(ep), {}).setdefault(ep["agent"], {})[ep["seed"]] = ep
    return out


def _score(runs: Mapping[int, Mapping[str, Any]]) -> tuple[float, float]:
    # Lower is better: the crash rate, then the mean RMSE (a crashed RMSE is a short episode's).
    eps = list(runs.values())
    crash = sum(bool(e["crashed"]) for e in eps) / len(eps)
    rmse = [e["rmse"] for e in eps if e.get("rmse") is not None and math.isfinite(e["rmse"])]
    return crash, (sum(rmse) / len(rmse) if rmse else math.inf)


def _is_learned(ep: Mapping[str, Any]) -> bool:
    # ``learned`` is set by the agent class; a record with a base law is a learner's as well.
    return bool(ep.get("learned")) or "base_spec" in ep


def _best(rows: Mapping[str, Mapping[int, Any]]) -> str | None:
    return min(rows, key=lambda a: _score(rows[a])) if rows else None


def _regret(ep: Mapping[str, Any]) -> float | None:
    value = ep.get("regret")  # RMSE / bound, set by shipcourse.benchmark.bounds.attach_regret
    return float(value) if isinstance(value, (int, float)) else None


def _bound(ep: Mapping[str, Any]) -> float | None:
    value = ep.get("bound_rmse")
    return float(value) if isinstance(value, (int, float)) else None


def _mean(values: Sequence[float | None]) -> float | None:
    v = [x for x in values if x is not None and math.isfinite(x)]
    return sum(v) / len(v) if v else None


def _num(x: float | None) -> str:
    return "-" if x is None else ("0" if x == 0 else f"{x:.3g}")


def _row_text(agent: str | None, runs: Mapping[int, Any] | None) -> str:
    if agent is None or not runs:
        return "-"
    crash, rmse = _score(runs)
    text = f"`{agent}` {_num(rmse if math.isfinite(rmse) else None)}"
    return text + (f" ({100 * crash:.0f}% crash)" if crash else "")


def analyse_cell(
    key: Cell,
    rows: Mapping[str, Mapping[int, Any]],
    gain: Mapping[str, Mapping[str, Any]],
) -> dict[str, Any]:
    """Best learned row, its base, best scripted row, the two paired comparisons and the
    regrets of one cell (``rows``: agent -> seed -> episode)."""
    learned = {a: r for a, r in rows.items() if any(_is_learned(e) for e in r.values())}
    scripted = {a: r for a, r in rows.items() if a not in learned}
    best_l, best_s = _best(learned), _best(scripted)
    out: dict[str, Any] = {
        "cell": cell_name(*key), "scenario": key[0], "sweep": key[1], "axis": key[2],
        "level": key[3], "learned": best_l, "scripted": best_s,
        "learned_text": _row_text(best_l, learned.get(best_l)),
        "scripted_text": _row_text(best_s, scripted.get(best_s)),
        "gain": None, "base": None, "versus": None,
    }  # fmt: skip
    if best_l is not None:
        out["gain"] = gain.get(best_l, {}).get(cell_name(*key))
        out["base"] = out["gain"]["base_spec"] if out["gain"] else None
    if best_l is not None and best_s is not None:
        seeds = [s for s in learned[best_l] if s in scripted[best_s]]
        pairs = [(learned[best_l][s], scripted[best_s][s]) for s in seeds]
        out["versus"] = compare_cell(pairs) if pairs else None
    for side, agent, table in (("learned", best_l, learned), ("scripted", best_s, scripted)):
        runs = table.get(agent, {}) if agent is not None else {}
        out[f"{side}_regret"] = _mean([_regret(e) for e in runs.values()])
    out["bound"] = _mean([_bound(e) for e in next(iter(rows.values())).values()])
    return out


def analyse(results: Mapping[str, Any]) -> list[dict]:
    """:func:`analyse_cell` for every cell of the run, main sweep first."""
    gain = results.get("learning_gain") or {}
    cells = _by_cell(results["episodes"])
    order = list(results.get("meta", {}).get("scenarios", []))
    keys = sorted(
        cells,
        key=lambda k: (k[1] != "main", order.index(k[0]) if k[0] in order else 99, k[2], k[3]),
    )
    return [analyse_cell(k, cells[k], gain) for k in keys]


VERSUS = {"better": "learned better", "worse": "scripted better", "tie": "tie", "mixed": "mixed"}


def versus_all(results: Mapping[str, Any], scenario: str) -> list[dict[str, Any]]:
    """Every learned row against every scripted row on the main sweep of ``scenario``, paired
    on the seeds both ran (:func:`compare_cell`), scripted rows best first: the check behind a
    "learned beats scripted" claim, which must hold against each row, not only the best."""
    cells = _by_cell(results["episodes"])
    rows = cells.get((scenario, "main", "", 0.0))
    if rows is None:
        have = sorted({k[0] for k in cells if k[1] == "main"})
        raise ValueError(f"no main-sweep episodes of {scenario!r} (have: {', '.join(have)})")
    learned = {a: r for a, r in rows.items() if any(_is_learned(e) for e in r.values())}
    scripted = {a: r for a, r in rows.items() if a not in learned}
    out = []
    for agent in sorted(learned, key=lambda a: _score(learned[a])):
        for other in sorted(scripted, key=lambda a: _score(scripted[a])):
            seeds = [s for s in learned[agent] if s in scripted[other]]
            pairs = [(learned[agent][s], scripted[other][s]) for s in seeds]
            out.append({"learned": agent, "scripted": other,
                        "learned_text": _row_text(agent, learned[agent]),
                        "scripted_text": _row_text(other, scripted[other]),
                        "versus": compare_cell(pairs) if pairs else None})  # fmt: skip
    return out


def versus_table(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """Markdown lines of :func:`versus_all`."""
    lines = [
        "| learned | scripted | n | RMSE ratio learned / scripted | crash-rate change | outcome |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        v = r["versus"]
        if v is None:
            lines.append(f"| {r['learned_text']} | {r['scripted_text']} | 0 | - | - | - |")
            continue
        lines.append(
            f"| {r['learned_text']} | {r['scripted_text']} | {v['n_seeds']} | "
            f"{interval_text(v['rmse_ratio'], 4)} | {interval_text(v['crash_rate_diff'], 2)} | "
            f"{VERSUS[outcome(v)]} |"
        )
    return lines


def _gain_text(entry: Mapping[str, Any] | None) -> str:
    return f"{interval_text(entry['rmse_ratio'], 4)} {outcome(entry)}" if entry else "-"


def _versus_text(versus: Mapping[str, Any] | None) -> str:
    if not versus:
        return "-"
    return f"{interval_text(versus['rmse_ratio'], 4)} {VERSUS[outcome(versus)]}"


def main_table(cells: Sequence[Mapping[str, Any]]) -> list[str]:
    """Markdown lines: one row per main-sweep scenario."""
    lines = [
        "| scenario | best learned | its base | learning gain | best scripted | "
        "learned / scripted | bound (rad) | regret learned / scripted |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c in cells:
        if c["sweep"] != "main":
            continue
        base = f"`{c['base']}`" if c.get("base") else "-"
        regret = f"{_num(c['learned_regret'])} / {_num(c['scripted_regret'])}"
        lines.append(
            f"| `{c['scenario']}` | {c['learned_text']} | {base} | {_gain_text(c['gain'])} | "
            f"{c['scripted_text']} | {_versus_text(c['versus'])} | {_num(c['bound'])} | "
            f"{regret} |"
        )
    return lines


def _tally(words: Sequence[str]) -> str:
    counts = {w: words.count(w) for w in dict.fromkeys(words)}
    return ", ".join(f"{n} {w}" for w, n in counts.items()) or "-"


def _most(names: Sequence[str | None]) -> str:
    names = [n for n in names if n]
    if not names:
        return "-"
    top = max(dict.fromkeys(names), key=names.count)
    return f"`{top}` ({names.count(top)} of {len(names)})"


def map_table(cells: Sequence[Mapping[str, Any]]) -> list[str]:
    """Markdown lines: one row per map scenario and axis, its levels tallied."""
    groups: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for c in cells:
        if c["sweep"] != "main":
            groups.setdefault((c["scenario"], c["axis"]), []).append(c)
    lines = [
        "| scenario | map axis | levels | best learned (most often) | learning gain of it | "
        "best scripted (most often) | learned / scripted |",
        "|---|---|---|---|---|---|---|",
    ]
    for (scenario, axis), group in groups.items():
        gains = [outcome(c["gain"]) for c in group if c.get("gain")]
        versus = [VERSUS[outcome(c["versus"])] for c in group if c.get("versus")]
        lines.append(
            f"| `{scenario}` | {axis} | {len(group)} | {_most([c['learned'] for c in group])} | "
            f"{_tally(gains)} | {_most([c['scripted'] for c in group])} | {_tally(versus)} |"
        )
    return lines


def _count(cells: Sequence[Mapping[str, Any]], key: str) -> dict[str, int]:
    words = [outcome(c[key]) for c in cells if c.get(key)]
    return {w: words.count(w) for w in ("better", "tie", "worse", "mixed")}


def _sentence(c: Mapping[str, Any]) -> str:
    text = f"- `{c['scenario']}`: "
    if c["learned"] is None:
        return text + f"no learned row; the best scripted row is {c['scripted_text']}."
    text += f"the best learned row is {c['learned_text']}"
    if c.get("gain"):
        g = c["gain"]
        text += (f"; against its base `{c['base']}` {WORDS[outcome(g)]} (RMSE ratio "
                 f"{interval_text(g['rmse_ratio'], 4)}, {g['n_seeds']} seed(s))")  # fmt: skip
    else:
        text += " (no base law)"
    if c.get("versus"):
        v = c["versus"]
        who = {"better": "it beats", "worse": "it loses to", "tie": "it ties with",
               "mixed": "it is mixed against"}[outcome(v)]  # fmt: skip
        text += (f"; {who} the best scripted row {c['scripted_text']} (ratio "
                 f"{interval_text(v['rmse_ratio'], 4)})")  # fmt: skip
    if c.get("bound") is not None:
        text += (
            f"; the physical limit is {_num(c['bound'])} rad (regret "
            f"{_num(c['learned_regret'])} learned, {_num(c['scripted_regret'])} scripted)"
        )
    return text + "."


def summary_lines(
    cells: Sequence[Mapping[str, Any]],
    results_gain: Mapping[str, Any] | None = None,
    not_run: Sequence[str] = (),
) -> list[str]:
    """The answer in a few sentences (the README block). ``not_run``: the registered scripted
    laws the run left out (its ``meta["opt_in_skipped"]``), named beside the claim they bound."""
    main = [c for c in cells if c["sweep"] == "main"]
    rest = [c for c in cells if c["sweep"] != "main"]
    lines = []
    for label, group in (("scenarios", main), ("map cells", rest)):
        if not group:
            continue
        g, v = _count(group, "gain"), _count(group, "versus")
        lines.append(
            f"- On {len(group)} {label}, the best learned row against its own base law: "
            f"better on {g['better']}, tie on {g['tie']}, worse on {g['worse']}, mixed on "
            f"{g['mixed']}; against the best scripted row: better on {v['better']}, tie on "
            f"{v['tie']}, worse on {v['worse']}, mixed on {v['mixed']}."
        )
    gain = [e for cells_ in (results_gain or {}).values() for e in cells_.values()]
    if gain:
        words = [outcome(e) for e in gain]
        lines.append(
            f"- Every learner with a base law on every cell ({len(gain)} comparisons): "
            + ", ".join(f"{w} {words.count(w)}" for w in ("better", "tie", "worse", "mixed"))
            + "."
        )
    wins = [c["scenario"] for c in main if c.get("versus") and outcome(c["versus"]) == "better"]
    caveat = ""
    if not_run:
        # "Best scripted" means the best of this run's rows: say which laws it did not run.
        caveat = (
            " (against this run's scripted rows; not in this run: "
            + ", ".join(f"`{a}`" for a in not_run)
            + ", which may track tighter there: run it by name, e.g. "
            + "`python evaluate.py --agents ROWS mpc --no-robustness`)"
        )
    lines.append(
        "- Learned beats scripted significantly on: "
        + (", ".join(f"`{w}`" for w in wins) if wins else "no scenario")
        + (caveat if wins else "")
        + "."
    )
    return lines


def render(results: Mapping[str, Any]) -> str:
    """The whole page (Markdown)."""
    cells = analyse(results)
    meta = results.get("meta", {})
    stamp = source_note(meta) + f"; this page: `{COMMAND}`"
    lines = [
        "# Verdict: when does a learned controller beat the model-based laws?",
        "",
        f"Generated from one benchmark run ({stamp}). Best row: the lowest crash rate, then the "
        "lowest mean RMSE (rad) over the held-out seeds. Learning gain: the best learned row "
        "against its own base law (the learned action held at 0); learned / scripted: the best "
        "learned row against the best scripted row; both are RMSE ratios (geometric mean over "
        "the same seeds, below 1 the learned row tracks tighter) with 95 % paired bootstrap "
        "intervals, and the outcome reads the ratio and the crash-rate difference (see "
        "docs/benchmark.md, Learning gain). Bound: the least RMSE any controller knowing the "
        "episode in advance can reach; regret: RMSE / bound (mean over seeds). The best learned "
        "row of a cell is picked among the learners on the same episodes, which favours it; the "
        "line on every learner with a base law counts each learner on each cell, unpicked.",
        "",
        "## The answer",
        "",
        *summary_lines(cells, results.get("learning_gain"), meta.get("opt_in_skipped") or ()),
        "",
        "## Per scenario",
        "",
        *(_sentence(c) for c in cells if c["sweep"] == "main"),
        "",
        *main_table(cells),
        "",
    ]
    if any(c["sweep"] != "main" for c in cells):
        lines += ["## Per map axis", "", "Each level of an axis is a cell; the counts are over "
                  "its levels.", "", *map_table(cells), ""]  # fmt: skip
    return "\n".join(lines)


def readme_block(results: Mapping[str, Any]) -> str:
    """The README's short verdict: the answer's lines and a link to the page."""
    meta = results.get("meta", {})
    return "\n".join([
        *summary_lines(
            analyse(results), results.get("learning_gain"), meta.get("opt_in_skipped") or ()
        ), "",
        f"Per scenario and map axis: [docs/verdict.md](docs/verdict.md) ({source_note(meta)}).",
    ])  # fmt: skip


def main(argv: Sequence[str] | None = None) -> int:
    """Write the verdict page (and the README block) from a run's results.json."""
    parser = argparse.ArgumentParser(prog="python -m shipcourse.benchmark.verdict")
    parser.add_argument("results", type=Path, help="a run's results.json")
    parser.add_argument("--out", type=Path, help="write the page here (default: print it)")
    parser.add_argument("--readme", type=Path, help="rewrite this file's verdict block")
    parser.add_argument(
        "--versus",
        metavar="SCENARIO",
        help="instead of the page, print every learned row against every scripted row on "
        "SCENARIO's main sweep (paired RMSE ratio and crash-rate change, 95 %% intervals)",
    )
    args = parser.parse_args(argv)
    try:
        results = json.loads(args.results.read_text())
        if args.versus is not None:
            print("\n".join(versus_table(versus_all(results, args.versus))))
            return 0
        page = render(results)
        if args.out is None:
            print(page)
        else:
            atomic_write_text(args.out, page.rstrip() + "\n")
        if args.readme is not None:
            text = replace_block(args.readme.read_text(), readme_block(results),
                                 START, END)  # fmt: skip
            atomic_write_text(args.readme, text)
    except (OSError, ValueError, KeyError) as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
