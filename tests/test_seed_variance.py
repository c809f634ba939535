"""benchmarks/seed_variance.py: the training record of a run folder or policy file, the tables."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import seed_variance  # noqa: E402

from agents.learned import MODELS_DIR  # noqa: E402

STEM = "ppo_gain-frigate-turns"


def test_record_of_a_policy_file_and_a_run_folder(tmp_path):
    shipped = seed_variance.training_record(MODELS_DIR / f"{STEM}.zip")
    meta = json.loads((MODELS_DIR / f"{STEM}.json").read_text())
    assert shipped["shipped"] and shipped["learner"] == "ppo-gain"
    assert shipped["selection_return"] == meta["selection"]["return"]
    assert (shipped["decisions_best"], shipped["decisions_run"]) == (
        meta["steps"],
        meta["run_steps"],
    )
    # the same policy as a run folder (best.* + metadata.json) with one byte changed: not shipped
    run = tmp_path / "run"
    run.mkdir()
    shutil.copy(MODELS_DIR / f"{STEM}.json", run / "best.json")
    (run / "best.zip").write_bytes((MODELS_DIR / f"{STEM}.zip").read_bytes() + b"\0")
    (run / "metadata.json").write_text(json.dumps({"steps": 123, "wall_time_s": 4.5}))
    record = seed_variance.training_record(run)
    assert not record["shipped"]
    assert (record["decisions_run"], record["wall_run_s"]) == (123, 4.5)


def test_tables_mean_and_sample_sd(tmp_path, capsys):
    base = seed_variance.training_record(MODELS_DIR / f"{STEM}.zip")
    records = []
    for seed, rmse in enumerate((1.0, 2.0, 3.0)):
        scores = {"canonical_rmse": rmse, "random_rmse": 10 * rmse, "random_episodes": 10}
        records.append(dict(base, seed=seed, random_crash_rate=0.1 * seed, **scores))
    saved = tmp_path / "sv.json"
    saved.write_text(json.dumps({"seeds": 10, "records": records}))
    assert seed_variance.main(["--tables", str(saved)]) == 0
    out = capsys.readouterr().out
    assert out.count("| ppo-gain | frigate-turns |") == 4  # three seeds and the summary row
    assert "| 3 | 2 +- 1 | 20 +- 10 | 3 of 30 |" in out  # (0 + 1 + 2) crashes of 10 each
    with pytest.raises(SystemExit):
        seed_variance.main([])
