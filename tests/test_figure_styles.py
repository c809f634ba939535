"""Figures a reader can read: one colour per agent grouped by family, legends outside the data,
labelled map axes, intervals clipped to the metric's range."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import agents
from shipcourse.benchmark.plan import TUNED_AGENTS
from shipcourse.benchmark.styles import agent_styles, clipped_errors, family

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "evaluation" / "results.json"


def test_every_default_agent_has_its_own_colour_and_its_family_s_line():
    names = [*agents.list_agents(), *TUNED_AGENTS, "safe:ppo", "mine/best"]
    twenty = agent_styles(names[:20])
    assert len({s.color for s in twenty.values()}) == 20  # up to 20 agents: 20 colours
    styles = agent_styles(names)
    assert len({(s.color, s.linestyle, s.marker) for s in styles.values()}) == len(names)
    assert family("ppo") == family("sac-residual") == family("mine/best") == "learned"
    assert family("zd:gamma=50") == family("azg-sinh") == "scripted"
    assert family("zero") == family("pid:gains=tuned") == "baseline"
    assert family("safe:ppo") == "learned" and styles["safe:ppo"].linewidth > 1.0
    assert {s.linestyle for a, s in styles.items() if family(a) == "learned"} == {"--"}
    # zero and sac-residual were both red: now they differ
    assert styles["zero"].color != styles["sac-residual"].color


@pytest.mark.parametrize(
    "mean, ci, low, high, expected",
    [
        (0.9, 0.3, 0.0, 1.0, (0.3, 0.1)),  # a fraction survived never above 1
        (0.1, 0.3, 0.0, 1.0, (0.1, 0.3)),  # nor below 0
        (2.0, 5.0, 2e-3, np.inf, (1.998, 5.0)),  # a log axis stays above 0
    ],
)
def test_intervals_are_clipped_to_the_metric_s_range(mean, ci, low, high, expected):
    assert clipped_errors(mean, ci, low, high) == pytest.approx(expected)


@pytest.fixture
def drawn(monkeypatch):
    from shipcourse.benchmark import figures  # matplotlib: loaded by the tests that draw

    figs = []
    monkeypatch.setattr(figures, "_save", lambda fig, path: figs.append(fig) or path)
    return figs


def test_trajectory_legend_is_outside_the_panels(drawn, tmp_path):
    t = np.linspace(0.0, 1.0, 50)
    tr = {"t": t, "yaw": t, "yaw_ref": t, "error": 1e-3 * t, "rudder": 0 * t, "rudder_max": 0.6}
    names = ["ppo", "zd", "zero"]
    from shipcourse.benchmark import figures

    figures.trajectory_figure(tmp_path / "x.png", "frigate-turns", dict.fromkeys(names, tr),
                              {"zd": True}, 0, names)  # fmt: skip
    (fig,) = drawn
    assert fig.legends and all(ax.get_legend() is None for ax in fig.axes)
    fig.canvas.draw()
    right = max(ax.get_window_extent().x1 for ax in fig.axes)
    assert fig.legends[0].get_window_extent().x0 >= right  # left edge past every panel
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "zd [scripted] (crashed)" in labels and "ppo [learned]" in labels


def test_every_map_panel_labels_its_axes(drawn, tmp_path):
    doc = json.loads(RESULTS.read_text())
    names = list(dict.fromkeys(s["agent"] for s in doc["summary"]))
    from shipcourse.benchmark import figures

    assert figures.map_figure(tmp_path / "m.png", doc["summary"], names, "phi0") is not None
    (fig,) = drawn
    panels = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    for ax in panels:
        assert "phi0 error" in ax.get_xlabel() and ax.get_ylabel() == "agent"
