"""The paper's Section IV case: what each controller does at dt = 1 ms, the continuous-time ZG
reference, Theorem 1, the activation ordering, and the reproduction's outputs.

The bounds below carry margins of about 10% over the values measured with the reproduction
(noted beside each); they are not tuned: the controllers run with the paper's parameters.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from shipcourse import paper

#: The paper's 40 s episodes at dt = 1 ms (40,000 steps each, seven controllers): seconds of CPU.
pytestmark = pytest.mark.slow

AT_1MS = ("zg", "azg", "azg-ps", "azg-sinh", "azg-comp", "azg-literal", "zd")


@pytest.fixture(scope="module")
def runs():
    return {(n, 1e-3): paper.run_agent(n, dt=1e-3) for n in AT_1MS}


@pytest.fixture(scope="module")
def zg_ct():
    return paper.continuous_reference("zg")


def test_zg_crashes_near_20_s_as_in_fig_2(runs):
    zg = runs[("zg", 1e-3)]
    assert zg.crashed
    assert 20.1 <= zg.end_time <= 20.4  # measured 20.261 s (phi0 dips to 10 at 20.28 s)
    assert zg.max_error_after(5.0) < 0.03  # tracks well until then: measured 0.027 rad


def test_zg_continuous_reference_crashes_at_the_same_time(runs, zg_ct):
    assert 20.1 <= zg_ct.crash_time <= 20.4  # Radau: measured 20.256 s
    assert abs(zg_ct.crash_time - runs[("zg", 1e-3)].end_time) < 0.02  # measured 0.005 s
    assert paper.compare_to_reference(runs[("zg", 1e-3)], zg_ct) < 0.025  # measured 0.02 rad


def test_theorem_1_lag_bound_on_the_continuous_reference(zg_ct):
    th = paper.theorem1_ratio(zg_ct)
    assert th["max_ratio"] <= 1.0  # measured 0.96
    # The lag is the quasi-static |mu*'|/(nu phi0^2) (median ratio measured 1.00002) and peaks
    # where phi0 is smallest (t = 14.01 s, phi0 = 10.2).
    assert th["median_local_ratio"] == pytest.approx(1.0, rel=0.01)
    assert th["phi0_at_max_lag"] < 20.0


def test_adaptive_zg_default_reading_loses_sliding_and_crashes(runs):
    """Measured, against the paper's Fig. 3: the default reading of (16) without the phi0' mu
    term crashes at 14.05 s. Where phi0' mu is large, c |b'| < |b' - phi0' mu| and the sliding
    mode is lost; the compensated law (next test) does not crash."""
    azg = runs[("azg", 1e-3)]
    assert azg.crashed and 13.9 <= azg.end_time <= 14.2  # measured 14.051 s
    assert np.abs(azg.error[azg.t <= 2.0]).max() > 0.45  # measured 0.50 rad by t = 2 s


def test_adaptive_zg_failure_is_continuous_time_not_discretization():
    # Shrinking dt makes the uncompensated law worse (measured 0.50 -> 1.01 rad at 2 s), while
    # the compensated law converges (0.052 -> 0.055 rad, the initial transient).
    short = {}
    for name in ("azg", "azg-comp"):
        for dt in (1e-3, 1e-4):
            r = paper.run_agent(name, dt=dt, horizon=2.0)
            short[(name, dt)] = float(np.abs(r.error).max())
    assert short[("azg", 1e-4)] > short[("azg", 1e-3)] > 0.45
    assert short[("azg-comp", 1e-4)] < 0.061 and short[("azg-comp", 1e-3)] < 0.061


def test_compensated_adaptive_zg_tracks(runs):
    c = runs[("azg-comp", 1e-3)]
    assert not c.crashed
    assert c.max_error_after(5.0) < 0.009  # measured 8.11e-3 rad (the ZD floor at 1 ms)
    assert c.stats["clipped"] == 0


def test_nonlinear_activations_survive_with_the_default_reading(runs):
    ps, sh = runs[("azg-ps", 1e-3)], runs[("azg-sinh", 1e-3)]
    assert not ps.crashed and not sh.crashed
    assert ps.max_error_after(5.0) < 0.097  # measured 0.088 rad
    assert sh.max_error_after(5.0) < 0.029  # measured 0.026 rad


def test_activation_ordering_of_theorems_3_and_4(runs):
    # Reaching time of the manifold f = 0 from f(0) = -2 pi, measured 23, 4 and 2 ms.
    tl, tp, ts = (runs[(n, 1e-3)].first_reach() for n in ("azg", "azg-ps", "azg-sinh"))
    assert ts < tp < tl


def test_paper_controllers_need_far_less_than_the_raised_limit(runs):
    for name in ("azg-ps", "azg-sinh", "azg-comp", "zd"):
        r = runs[(name, 1e-3)]
        assert r.stats["clipped"] == 0
        assert np.abs(r.command).max() < 12.1  # measured 8.6 to 11.0 rad


def test_outputs_are_written(runs, zg_ct, tmp_path):
    summary = paper.write_outputs(tmp_path, runs, {"zg": zg_ct}, log=lambda *_: None)
    for fname, _ in paper.FIGURES.values():
        assert (tmp_path / fname).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "overlay.png").stat().st_size > 10_000
    table = (tmp_path / "verdicts.md").read_text()
    for key in ("Fig. 2", "Theorem 1", "Theorem 2", "Theorems 3-4", "as printed", "phi0' mu"):
        assert key in table
    assert len(summary["verdicts"]) == 7
    assert math.isfinite(summary["theorem1"]["max_ratio"])
    assert "| zg | 0.001 | 20.26" in (tmp_path / "dt_convergence.md").read_text()


def test_reproduce_rejects_a_dt_list_without_1_ms(tmp_path):
    with pytest.raises(ValueError, match="dts"):
        paper.reproduce(tmp_path, dts=(0.01,))


def test_continuous_time_adaptive_zg_theorem_2_needs_the_phi0_dot_term():
    # Filippov solutions (Radau off the manifold, the equivalent control on it).
    comp = paper.filippov_reference("azg-comp")
    assert not comp.failure and math.isnan(comp.crash_time) and comp.t[-1] == 40.0
    assert 0.015 < comp.reach_time < 0.03  # measured 0.0222 s
    assert comp.switches == 2  # reaches the manifold once and never leaves it
    e = paper.ref_error(comp)
    assert np.abs(e[comp.t >= 5.0]).max() < 1e-6  # measured 1.9e-9 rad: the error goes to zero
    plain = paper.filippov_reference("azg", horizon=3.0)
    assert plain.switches > 2  # leaves the manifold (measured 7 phases by 3 s)
    assert np.abs(paper.ref_error(plain)).max() > 0.5  # measured 1.22 rad (compensated: 0.055)


def test_continuous_time_literal_reading_reaches_and_slides():
    lit = paper.continuous_reference("azg-literal", horizon=3.0)
    assert 0.2 < lit.reach_time < 0.4  # measured 0.283 s
    assert np.abs(paper.ref_error(lit)).max() < 0.2  # measured 0.135 rad
