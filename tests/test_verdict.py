"""The verdict page: best learned row, its base, best scripted row, from one results file."""

from __future__ import annotations

import json

from shipcourse.benchmark.learning_gain import learning_gain
from shipcourse.benchmark.verdict import analyse, main, readme_block, render, versus_all

BASE = "zd:gamma=0.2"


def _ep(agent, seed, rmse, crashed=False, learned=False, scenario="frigate-turns-random"):
    ep = {"agent": agent, "scenario": scenario, "seed": seed, "sweep": "main", "axis": "",
          "level": 0.0, "rmse": rmse, "return": 1.0, "crashed": crashed, "learned": learned}  # fmt: skip
    if agent == "learner":
        ep["base_spec"] = BASE
    return ep


def _results():
    seeds = range(10_000, 10_008)
    eps = [_ep("learner", s, 0.8e-2 + 1e-4 * k, learned=True) for k, s in enumerate(seeds)]
    eps += [_ep("plain", s, 5e-2, learned=True) for s in seeds]
    eps += [_ep(BASE, s, 1e-2 + 1e-4 * k) for k, s in enumerate(seeds)]
    # a scripted law no list names (as lqg or mpc would be): tighter still, but crashes once
    eps += [_ep("newlaw:q=3", s, 0.5e-2, crashed=s == 10_000) for s in seeds]
    eps += [_ep("zd", s, 2e-2) for s in seeds]
    meta = {"scenarios": ["frigate-turns-random"], "command": ["evaluate.py"],
            "git_commit": "abcdef0123456789"}  # fmt: skip
    return {"episodes": eps, "meta": meta, "learning_gain": learning_gain(eps)}


def test_best_rows_are_picked_by_crash_rate_then_rmse_and_compared_paired():
    (cell,) = analyse(_results())
    assert cell["learned"] == "learner" and cell["base"] == BASE
    # newlaw tracks tighter but crashes on one seed: zd's base row is the best scripted row
    assert cell["scripted"] == BASE
    assert cell["gain"]["rmse_ratio"]["high"] < 1.0 and cell["versus"]["rmse_ratio"]["high"] < 1.0


def test_an_unlisted_scripted_row_is_a_candidate_and_the_bound_gives_regret():
    results = _results()
    for ep in results["episodes"]:
        if ep["agent"] == "newlaw:q=3":
            ep["crashed"] = False
        ep["bound_rmse"], ep["regret"] = 2.5e-3, ep["rmse"] / 2.5e-3
    (cell,) = analyse(results)
    assert cell["scripted"] == "newlaw:q=3"
    assert cell["bound"] == 2.5e-3 and abs(cell["scripted_regret"] - 2.0) < 1e-12
    page = render(results)
    assert "learning is significantly better" in page and "`newlaw:q=3`" in page
    assert "it loses to the best scripted row" in page
    assert "git abcdef0123" in page


def test_a_win_names_the_opt_in_laws_the_run_left_out():
    results = _results()
    assert "not in this run" not in readme_block(results)  # every law ran
    results["meta"]["opt_in_skipped"] = ["mpc"]
    block = readme_block(results)
    assert (
        "Learned beats scripted significantly on: `frigate-turns-random` (against this run's"
        in block
    )
    assert "not in this run: `mpc`" in block and "not in this run: `mpc`" in render(results)


def test_command_writes_the_page_and_the_readme_block(tmp_path):
    path = tmp_path / "results.json"
    path.write_text(json.dumps(_results()))
    readme = tmp_path / "README.md"
    readme.write_text("# x\n<!-- verdict:start -->\nold\n<!-- verdict:end -->\nrest\n")
    out = tmp_path / "verdict.md"
    assert main([str(path), "--out", str(out), "--readme", str(readme)]) == 0
    assert out.read_text().startswith("# Verdict")
    text = readme.read_text()
    assert "old" not in text and "docs/verdict.md" in text and text.endswith("rest\n")
    assert main([str(tmp_path / "missing.json")]) == 1


def test_versus_pairs_every_learned_row_with_every_scripted_row(tmp_path, capsys):
    # Hand-computed: learner / zd per seed 0.5, 0.8, 1.0, 0.4 -> geometric mean 0.16^(1/4).
    eps = [_ep("learner", 10_000 + k, r, learned=True) for k, r in enumerate((1, 1.6, 3, 0.8))]
    eps += [_ep("zd", 10_000 + k, r) for k, r in enumerate((2, 2, 3, 2))]
    eps += [_ep(BASE, 10_000 + k, 1.0, crashed=k == 3) for k in range(4)]
    rows = versus_all({"episodes": eps}, "frigate-turns-random")
    # scripted rows best first: zd (no crash) before the base (one crash of four)
    assert [(r["learned"], r["scripted"]) for r in rows] == [("learner", "zd"), ("learner", BASE)]
    ratio = rows[0]["versus"]["rmse_ratio"]
    assert abs(ratio["value"] - 0.16**0.25) < 1e-12 and ratio["low"] <= ratio["value"]
    assert 0.4 <= ratio["low"] and ratio["high"] <= 1.0
    # against the base: ratios 1, 1.6, 3 over the three pairs both survive; crash change -1/4
    base = rows[1]["versus"]
    assert abs(base["rmse_ratio"]["value"] - 4.8 ** (1 / 3)) < 1e-12 and base["n_rmse"] == 3
    assert base["crash_rate_diff"]["value"] == -0.25
    path = tmp_path / "results.json"
    path.write_text(json.dumps({"episodes": eps}))
    assert main([str(path), "--versus", "frigate-turns-random"]) == 0
    out = capsys.readouterr().out
    assert "| `learner` 1.6 | `zd` 2.25 | 4 | 0.6325 [" in out
    assert main([str(path), "--versus", "paper-random"]) == 1
    assert "no main-sweep episodes of 'paper-random'" in capsys.readouterr().err
