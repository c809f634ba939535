"""evaluate.py --ray-address: the batches as Ray tasks write the files a local run writes."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path
from typing import Any

import pytest
from conftest import skip_module_without

from shipcourse.benchmark.cli import main

# Skipped without Ray, checked without importing it (the imports above need no Ray).
skip_module_without("ray")

# Two agents on the map's two scenarios with the robustness map: batches of every kind (main
# episodes, model-error, delay and noise cells, the paper case's dt levels), short episodes.
ARGS = ["--agents", "pid", "zd", "--scenarios", "paper", "frigate-turns", "--seeds", "2",
        "--horizon", "0.5", "--robustness", "--no-figures", "--no-progress"]  # fmt: skip


def timeless(value: Any) -> Any:
    """``value`` without wall-clock entries (``wall_time`` and the like differ run to run)."""
    if isinstance(value, dict):
        return {k: timeless(v) for k, v in value.items() if "wall" not in k}
    if isinstance(value, list):
        return [timeless(v) for v in value]
    return value


def markdown_timeless(text: str) -> list[list[str]]:
    """The Markdown tables' cells without the columns whose header names a wall time."""
    out, drop = [], set()
    for line in text.splitlines():
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", line.strip().strip("|"))]
        if not line.startswith("|"):
            drop = set()
        elif not drop and any("wall" in c for c in cells):
            drop = {i for i, c in enumerate(cells) if "wall" in c}
        out.append([c for i, c in enumerate(cells) if i not in drop])
    return out


def csv_rows(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return [timeless(row) for row in csv.DictReader(f)]


@pytest.mark.slow
@pytest.mark.ray
def test_ray_run_writes_the_files_of_a_local_run(tmp_path: Path, request) -> None:
    local, remote = tmp_path / "local", tmp_path / "ray"
    assert main([*ARGS, "--workers", "2", "--out", str(local)]) == 0  # forks: before Ray starts
    request.getfixturevalue("ray_local")  # the session's Ray instance, which the run joins
    assert main([*ARGS, "--ray-address", "local", "--out", str(remote)]) == 0
    a = json.loads((local / "results.json").read_text())
    b = json.loads((remote / "results.json").read_text())
    assert b["meta"]["ray_address"] == "local" and a["meta"]["ray_address"] is None
    assert b["meta"]["complete"] and b["meta"]["episodes_done"] == a["meta"]["episodes_done"] > 0
    assert not b["failed"] and not b["skipped"]
    for key in a:
        if key != "meta":
            assert timeless(b[key]) == timeless(a[key]), key
    for name in ("results.csv", "summary.csv"):
        assert csv_rows(remote / name) == csv_rows(local / name), name
    md = [markdown_timeless((d / "results.md").read_text()) for d in (remote, local)]
    assert md[0] == md[1] and len(md[0]) > 10
