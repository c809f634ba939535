"""Reproduction of Fu et al. (2019), Sec. IV: Figs. 2-5, a continuous-time reference, a dt table
and a table of the paper's claims with a verdict and the number behind each.

``python -m agents.paper --out results/paper`` (or ``reproduce(out_dir)``) writes, under
``out_dir``: ``fig2_zg.png``, ``fig3_azg.png``, ``fig4_azg_ps.png``, ``fig5_azg_sinh.png`` (four
panels each: output and desired path, tracking error, the error on a log scale, control input),
``overlay.png`` (the four compared, plus the ``phi0'``-compensated variant), ``verdicts.md``,
``dt_convergence.md`` and ``summary.json``.

Sampled-data runs go through ``ShipCourse-v0`` (``scenario="paper"``) with the agents of
:mod:`agents.zeroing`; the rudder limit is raised (``rudder_max=RUDDER_MAX``) so that the
paper's unconstrained laws are not clipped. Continuous-time references: the ZG and ZD closed
loops are smooth ODEs (plant and controller in one state) and are solved with scipy's stiff
``Radau``; the adaptive laws are discontinuous at ``f = 0`` (sliding mode), so their reference
is the sequence of sampled-data runs as ``dt`` shrinks (the dt table).
"""

from __future__ import annotations

import argparse
import json
import math
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from scipy.integrate import solve_ivp

import ship_course_env  # noqa: F401  (registers ShipCourse-v0)
from ship_course_env._atomic import atomic_write_text, atomic_write_with
from ship_course_env.dynamics import yaw_acceleration
from ship_course_env.scenarios import make_scenario

from . import make_agent
from .zeroing import b_from_info, drift_slope, zd_b, zd_b_dot

#: Rudder limit for the paper runs (rad): far above what the laws need before they diverge.
RUDDER_MAX = 1e4
#: The four controllers of Figs. 2-5, and the variants the verdict table adds.
FIGURES = {
    "zg": ("fig2_zg.png", "Fig. 2: ZG controller (11)"),
    "azg": ("fig3_azg.png", "Fig. 3: adaptive ZG (15)-(16), linear (17)"),
    "azg-ps": ("fig4_azg_ps.png", "Fig. 4: adaptive ZG (20), power-sigmoid (18)"),
    "azg-sinh": ("fig5_azg_sinh.png", "Fig. 5: adaptive ZG (20), hyperbolic sine (19)"),
}
PAPER_AGENTS = tuple(FIGURES)
EXTRA_AGENTS = ("zd", "azg-comp", "azg-literal")
#: Transient excluded from the "after the transient" error figures (s).
TRANSIENT = 5.0


@dataclass
class Run:
    """One sampled-data episode. Arrays are per control instant ``t_k``."""

    name: str
    dt: float
    t: np.ndarray
    y: np.ndarray
    yd: np.ndarray
    error: np.ndarray
    f: np.ndarray
    command: np.ndarray
    on_manifold: np.ndarray
    crashed: bool
    end_time: float
    stats: dict[str, Any] = field(default_factory=dict)
    wall: float = 0.0

    def max_error_after(self, t0: float = TRANSIENT) -> float:
        """Largest ``|y - y_d|`` for ``t >= t0`` (NaN when the run ended before ``t0``)."""
        m = self.t >= t0
        return float(np.max(np.abs(self.error[m]))) if m.any() else math.nan

    def first_reach(self) -> float:
        """End of the reaching phase: the first interval whose update lands on ``f = 0``.

        The sampled residual itself never stays at zero (the plant moves ``f`` by about
        ``-b' dt`` between samples), so the controller's own landing on the manifold is the
        measure of its convergence speed. NaN for laws without a manifold (ZG) or without it
        ever being reached.
        """
        idx = np.flatnonzero(self.on_manifold > 0.5)
        return float(self.t[idx[0]] + self.dt) if idx.size else math.nan

    def summary(self) -> dict[str, Any]:
        return {
            "agent": self.name,
            "dt": self.dt,
            "crashed": self.crashed,
            "end_time": self.end_time,
            "max_abs_error_after_5s": self.max_error_after(),
            "rmse": float(np.sqrt(np.mean(self.error**2))) if self.error.size else math.nan,
            "max_abs_command": float(np.max(np.abs(self.command))) if self.command.size else 0.0,
            "reach_time": self.first_reach(),
            "wall_s": self.wall,
            "clipped": int(self.stats.get("clipped", 0)),
        }


def make_paper_env(dt: float = 1e-3, rudder_max: float = RUDDER_MAX, **overrides: Any) -> gym.Env:
    """The paper case (Sec. IV) at control interval ``dt`` with an explicit rudder limit."""
    return gym.make("ShipCourse-v0", scenario="paper", dt=dt, rudder_max=rudder_max, **overrides)


def run_agent(
    name: str,
    dt: float = 1e-3,
    rudder_max: float = RUDDER_MAX,
    record: bool = True,
    seed: int = 0,
    horizon: float = 40.0,
    **params: Any,
) -> Run:
    """Run agent ``name`` (built with ``params``) on the paper case; ``record`` keeps the
    trajectory and the ZD residual ``f`` at each sample."""
    env = make_paper_env(dt, rudder_max, horizon=horizon)
    agent = make_agent(name, env, **params)
    obs, info = env.reset(seed=seed)
    agent.reset()
    gamma = getattr(agent, "gamma", 5.0)
    rows: list[tuple[float, ...]] = []
    last_reached = 0
    start = time.process_time()
    while True:
        if record:
            mu = getattr(agent, "mu", 0.0)
            f = info["phi0"] * mu - b_from_info(info, gamma)
        action = agent.act(obs, info)
        if record:
            reached = agent.stats.get("reached", 0)
            landed = 1.0 if reached > last_reached else 0.0
            last_reached = reached
            rows.append(
                (
                    info["t"],
                    info["yaw_true"],
                    info["yaw_ref"],
                    info["error_true"],
                    f,
                    float(action[0]) * rudder_max,
                    landed,
                )
            )
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    wall = time.process_time() - start
    env.close()
    arr = np.array(rows) if rows else np.zeros((0, 7))
    return Run(
        name,
        dt,
        *arr.T,
        crashed=bool(info["crashed"]),
        end_time=float(info["t"]),
        stats=dict(agent.stats),
        wall=wall,
    )


def time_paper_case(names: Sequence[str] = PAPER_AGENTS, dt: float = 1e-3) -> dict[str, float]:
    """CPU seconds (one core, ``time.process_time``) of each agent's episode, without recording."""
    return {n: run_agent(n, dt=dt, record=False).wall for n in names}


# ---- continuous-time references of the smooth closed loops --------------------------------------
@dataclass
class Reference:
    """Dense continuous-time solution: ``t``, ``x1``, ``x2``, ``mu`` and the crash time (or NaN)."""

    name: str
    t: np.ndarray
    x1: np.ndarray
    x2: np.ndarray
    mu: np.ndarray
    crash_time: float
    mu_star: np.ndarray
    phi0: np.ndarray
    reach_time: float = math.nan
    switches: int = 0
    failure: str = ""


def _paper_model() -> tuple[Any, Any, float, float, float]:
    sc = make_scenario("paper")
    schedule, phi1, phi2 = sc.plant()
    return schedule, sc.path(), phi1, phi2, sc.crash_yaw_rate


def continuous_reference(
    name: str = "zg",
    gamma: float = 5.0,
    nu: float = 2.0,
    c: float = 2.0,
    horizon: float = 40.0,
    rtol: float = 1e-9,
    atol: float = 1e-11,
    max_points: int = 40001,
) -> Reference:
    """A smooth closed loop on the paper case as one ODE, solved by ``Radau``.

    ``zg``: state ``(x1, x2, mu)`` with (11), ``mu' = -nu phi0 (phi0 mu - b)`` (stiff:
    ``nu phi0^2`` up to 8e6 1/s; the analytic Jacobian is passed). ``zd``: (8), ``mu = b/phi0``
    is algebraic, so the state is ``(x1, x2)``. ``azg-literal``: (15) with the printed (16) and
    the linear activation, ``mu' = (-c/f + b')/phi0``, smooth while ``f != 0`` (there
    ``f' = phi0' mu - c/f``: the ``b'`` terms cancel, ``phi0' mu`` does not); on reaching
    ``|f| = 1e-4`` the solution continues on the manifold ``f = 0``, which is the ZD loop (the
    sliding solution of a law that pushes into ``f = 0`` from both sides). A terminal event stops
    at ``|x2| = crash_yaw_rate`` (the env's crash rule).
    """
    if name not in ("zg", "zd", "azg-literal"):
        raise ValueError(
            f"name={name!r}: a smooth continuous-time reference exists for 'zg', 'zd', "
            "'azg-literal'"
        )
    schedule, path, phi1, phi2, crash = _paper_model()

    def terms(t: float, x1: float, x2: float) -> tuple[float, float, float]:
        phi0 = schedule(t)[0]
        yd, yd1, yd2, _ = path(t)
        return (
            phi0,
            zd_b(x1, x2, phi0, phi1, phi2, yd, yd1, yd2, gamma),
            drift_slope(x2, phi0, phi1, phi2),
        )

    def zg_rhs(t: float, s: np.ndarray) -> list[float]:
        x1, x2, mu = s
        phi0, b, _ = terms(t, x1, x2)
        return [x2, yaw_acceleration(x2, mu, phi0, phi1, phi2, 0.0), -nu * phi0 * (phi0 * mu - b)]

    def zg_jac(t: float, s: np.ndarray) -> np.ndarray:
        x1, x2, _mu = s
        phi0, _, slope = terms(t, x1, x2)
        g2 = gamma * gamma
        return np.array(
            [
                [0.0, 1.0, 0.0],
                [0.0, slope, phi0],
                [-nu * phi0 * g2, -nu * phi0 * (slope + 2.0 * gamma), -nu * phi0 * phi0],
            ]
        )

    def zd_rhs(t: float, s: np.ndarray) -> list[float]:
        x1, x2 = s[0], s[1]
        phi0, b, _ = terms(t, x1, x2)
        return [x2, yaw_acceleration(x2, b / phi0, phi0, phi1, phi2, 0.0)]

    def literal_f(t: float, s: np.ndarray) -> float:
        phi0, b, _ = terms(t, s[0], s[1])
        return phi0 * s[2] - b

    def literal_rhs(t: float, s: np.ndarray) -> list[float]:
        x1, x2, mu = s
        phi0, b, _ = terms(t, x1, x2)
        _, yd1, yd2, yd3 = path(t)
        b_dot = zd_b_dot(x2, mu, phi0, phi1, phi2, yd1, yd2, yd3, gamma)
        f = phi0 * mu - b
        return [x2, yaw_acceleration(x2, mu, phi0, phi1, phi2, 0.0), (-c / f + b_dot) / phi0]

    def crash_event(t: float, s: np.ndarray) -> float:
        return crash - abs(s[1])

    def manifold_event(t: float, s: np.ndarray) -> float:
        return abs(literal_f(t, s)) - 1e-4

    crash_event.terminal = True  # type: ignore[attr-defined]
    manifold_event.terminal = True  # type: ignore[attr-defined]
    opts = {"method": "Radau", "rtol": rtol, "atol": atol, "dense_output": True}
    reach_time, crash_time = math.nan, math.nan
    if name == "zg":
        first = solve_ivp(zg_rhs, (0.0, horizon), [0.0, 0.0, 0.0], jac=zg_jac,
                          events=crash_event, **opts)  # fmt: skip
    elif name == "zd":
        first = solve_ivp(zd_rhs, (0.0, horizon), [0.0, 0.0], events=crash_event, **opts)
    else:
        first = solve_ivp(literal_rhs, (0.0, horizon), [0.0, 0.0, 0.0],
                          events=[crash_event, manifold_event], **opts)  # fmt: skip
    phases = [(first, name != "zd")]
    if first.t_events[0].size:
        crash_time = float(first.t_events[0][0])
    elif name == "azg-literal" and first.t_events[1].size:
        reach_time = float(first.t_events[1][0])
        second = solve_ivp(zd_rhs, (reach_time, horizon), first.y[:2, -1], events=crash_event,
                           **opts)  # fmt: skip
        phases.append((second, False))
        if second.t_events[0].size:
            crash_time = float(second.t_events[0][0])
    ref = _assemble(name, phases, schedule, lambda t, a, v: terms(t, a, v)[1], crash_time,
                    max_points)  # fmt: skip
    ref.reach_time = reach_time
    return ref


GAIN_CAP = 1e12
#: Adaptive laws with a Filippov (sliding-mode) continuous-time reference: (activation, compensate).
FILIPPOV = {
    "azg": ("linear", False),
    "azg-ps": ("power-sigmoid", False),
    "azg-sinh": ("sinh", False),
    "azg-comp": ("linear", True),
}


def filippov_reference(name: str = "azg", **kwargs: Any) -> Reference:
    """Continuous-time (Filippov) solution of the adaptive ZG; see :func:`_filippov`."""
    with warnings.catch_warnings():
        return _filippov(name, **kwargs)


def _filippov(
    name: str = "azg",
    gamma: float = 5.0,
    c: float = 2.0,
    horizon: float = 40.0,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    max_switches: int = 400,
    max_points: int = 40001,
) -> Reference:
    """Continuous-time (Filippov) solution of the adaptive ZG (15)-(16), default reading, (20).

    The law ``mu' = -(c |B| / phi0) sign(f) g(|f|)`` (``B = b'``, or ``b' - phi0' mu`` for
    ``azg-comp``; ``g = sigma(r)/r``) is smooth off the manifold ``f = 0`` and is solved there by
    ``Radau`` until ``f`` reaches 0 (event). On the manifold the solution slides with the
    equivalent control ``mu = b/phi0`` (the ZD loop) as long as the law can hold it, i.e. while
    ``|b' - phi0' mu| <= c g(0+) |B|`` (``f' = phi0' mu + phi0 mu' - b'`` must vanish with
    ``|phi0 mu'| <= c g(0+) |B|``); when that fails (event) it leaves the manifold in the
    direction of ``phi0' mu - b'`` and the reaching phase starts again. Stops at a crash or after
    ``max_switches`` phases (recorded in ``switches``).
    """
    from .activations import make_activation

    if name not in FILIPPOV:
        raise ValueError(f"name={name!r}: must be one of {', '.join(FILIPPOV)}")
    act_name, compensate = FILIPPOV[name]
    act = make_activation(act_name)
    g0 = act.gain_at_zero
    schedule, path, phi1, phi2, crash = _paper_model()

    def quantities(t: float, x1: float, x2: float, mu: float) -> tuple[float, ...]:
        phi0, phi0_dot = schedule(t)
        yd, yd1, yd2, yd3 = path(t)
        b = zd_b(x1, x2, phi0, phi1, phi2, yd, yd1, yd2, gamma)
        b_dot = zd_b_dot(x2, mu, phi0, phi1, phi2, yd1, yd2, yd3, gamma)
        big_b = b_dot - phi0_dot * mu if compensate else b_dot
        return phi0, phi0_dot, b, b_dot, big_b

    def reach_rhs(t: float, s: np.ndarray) -> list[float]:
        x1, x2, mu = s
        phi0, _, b, _, big_b = quantities(t, x1, x2, mu)
        f = phi0 * mu - b
        r = abs(f)
        # The gain ratio is capped at GAIN_CAP (sinh(3r)/r passes 1e12 only for r > 9.8, which
        # the reaching phase crosses in nanoseconds): Radau's finite-difference Jacobian probes
        # states far off the trajectory, where sinh would overflow to inf * 0 = NaN.
        gain = min(act.gain(r), GAIN_CAP)
        rate = -c * abs(big_b) / phi0 * math.copysign(gain, f) if r > 0.0 else 0.0
        return [x2, yaw_acceleration(x2, mu, phi0, phi1, phi2, 0.0), rate]

    def reach_event(t: float, s: np.ndarray) -> float:
        phi0, _, b, _, _ = quantities(t, s[0], s[1], s[2])
        return phi0 * s[2] - b

    def slide_mu(t: float, x1: float, x2: float) -> float:
        phi0 = schedule(t)[0]
        yd, yd1, yd2, _ = path(t)
        return zd_b(x1, x2, phi0, phi1, phi2, yd, yd1, yd2, gamma) / phi0

    def slide_rhs(t: float, s: np.ndarray) -> list[float]:
        mu = slide_mu(t, s[0], s[1])
        return [s[1], yaw_acceleration(s[1], mu, schedule(t)[0], phi1, phi2, 0.0)]

    def slide_margin(t: float, s: np.ndarray) -> float:
        mu = slide_mu(t, s[0], s[1])
        _, phi0_dot, _, b_dot, big_b = quantities(t, s[0], s[1], mu)
        return c * g0 * abs(big_b) - abs(b_dot - phi0_dot * mu)

    def crash_event(t: float, s: np.ndarray) -> float:
        return crash - abs(s[1])

    for ev in (crash_event, reach_event, slide_margin):
        ev.terminal = True  # type: ignore[attr-defined]
    slide_margin.direction = -1  # type: ignore[attr-defined]
    opts = {"method": "Radau", "rtol": rtol, "atol": atol, "dense_output": True}
    t0, state, mode = 0.0, np.zeros(3), "reach"
    phases: list[tuple[Any, bool]] = []
    reach_time, crash_time = math.nan, math.nan
    failure = ""
    warnings.simplefilter("ignore", RuntimeWarning)  # Radau's Jacobian probes overflow harmlessly
    while t0 < horizon and len(phases) < max_switches:
        reaching = mode == "reach"
        rhs, switch = (reach_rhs, reach_event) if reaching else (slide_rhs, slide_margin)
        try:
            sol = solve_ivp(rhs, (t0, horizon), state, events=[crash_event, switch], **opts)
        except (ValueError, OverflowError, FloatingPointError) as exc:
            failure = f"solver failed after t = {t0:.4f} s ({exc})"
            break
        if sol.status < 0:
            failure = f"solver stopped at t = {sol.t[-1]:.4f} s: {sol.message}"
        phases.append((sol, reaching))
        if sol.t_events[0].size:
            crash_time = float(sol.t_events[0][0])
            break
        if not sol.t_events[1].size:
            break
        t0 = float(sol.t_events[1][0])
        x1, x2 = sol.y_events[1][0][:2]
        if reaching:
            reach_time = t0 if math.isnan(reach_time) else reach_time
            state, mode = np.array([x1, x2]), "slide"
        else:
            mu = slide_mu(t0, x1, x2)
            phi0, phi0_dot, _, b_dot, _ = quantities(t0, x1, x2, mu)
            # Leave the manifold on the side the drift phi0' mu - b' pushes f to.
            mu += math.copysign(1e-9 * (1.0 + abs(mu)), phi0_dot * mu - b_dot) / phi0
            state, mode = np.array([x1, x2, mu]), "reach"
    ref = _assemble(name, phases, schedule, lambda t, a, v: slide_mu(t, a, v) * schedule(t)[0],
                    crash_time, max_points)  # fmt: skip
    if not failure and len(phases) >= max_switches and ref.t[-1] < horizon:
        failure = f"stopped after {max_switches} phases at t = {ref.t[-1]:.4f} s"
    ref.reach_time, ref.switches, ref.failure = reach_time, len(phases), failure
    return ref


def _assemble(
    name: str, phases: list[tuple[Any, bool]], schedule: Any, b_of: Any, crash_time: float,
    max_points: int,
) -> Reference:  # fmt: skip
    """Sample the piecewise dense solutions on a uniform grid (later phases win at the seams)."""
    t_end = float(phases[-1][0].t[-1])
    t = np.linspace(0.0, t_end, max(2, min(max_points, int(t_end / 1e-3) + 1)))
    x1, x2, mu = np.zeros_like(t), np.zeros_like(t), np.zeros_like(t)
    phi0 = np.array([schedule(tt)[0] for tt in t])
    b = np.zeros_like(t)
    for sol, has_mu in phases:
        m = (t >= sol.t[0]) & (t <= sol.t[-1])
        if not m.any():
            continue
        s = sol.sol(t[m])
        x1[m], x2[m] = s[0], s[1]
        bm = np.array([b_of(tt, a, v) for tt, a, v in zip(t[m], s[0], s[1])])
        b[m] = bm
        mu[m] = s[2] if has_mu else bm / phi0[m]
    return Reference(name, t, x1, x2, mu, crash_time, b / phi0, phi0)


def theorem1_ratio(
    ref: Reference, nu: float = 2.0, t0: float = 1.0, margin: float = 0.5
) -> dict[str, float]:
    """Theorem 1 check on the ZG reference: ``|E| = |mu - mu*|`` against ``Theta/(nu phi0^2)``.

    ``Theta = max |mu*'|`` over ``[t0, t_end - margin]`` (``mu*'`` by finite differences of
    ``mu* = b/phi0`` on the dense output). Returns the largest ratio of ``|E|`` to the bound (the
    theorem holds if it is at most 1) and where the lag and the bound peak.
    """
    t_end = ref.crash_time if math.isfinite(ref.crash_time) else float(ref.t[-1])
    m = (ref.t >= t0) & (ref.t <= t_end - margin)
    t, e = ref.t[m], np.abs(ref.mu[m] - ref.mu_star[m])
    dmu = np.abs(np.gradient(ref.mu_star, ref.t))[m]
    theta = float(dmu.max())
    bound = theta / (nu * ref.phi0[m] ** 2)
    ratio = e / bound
    i = int(np.argmax(e))
    # The quasi-static lag of a fast first-order filter: E ~ -mu*'/(nu phi0^2), pointwise.
    local = e / np.maximum(dmu / (nu * ref.phi0[m] ** 2), 1e-300)
    return {
        "theta": theta,
        "max_ratio": float(ratio.max()),
        "max_lag": float(e[i]),
        "t_max_lag": float(t[i]),
        "phi0_at_max_lag": float(ref.phi0[m][i]),
        "median_local_ratio": float(np.median(local)),
    }


def compare_to_reference(run: Run, ref: Reference) -> float:
    """Largest ``|y_run - x1_ref|`` on the common time span (interpolating the reference)."""
    t_end = min(run.end_time, float(ref.t[-1]))
    if ref.crash_time == ref.crash_time:
        t_end = min(t_end, ref.crash_time - 0.5)
    m = run.t <= t_end
    return float(np.max(np.abs(run.y[m] - np.interp(run.t[m], ref.t, ref.x1))))


# ---- tables -------------------------------------------------------------------------------------
def _fmt(x: float, digits: int = 3) -> str:
    if isinstance(x, bool):
        return "yes" if x else "no"
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    return f"{x:.{digits}g}"


def ref_error(ref: Reference) -> np.ndarray:
    """Tracking error ``x1 - y_d`` of a continuous-time reference on its grid."""
    path = _paper_model()[1]
    return ref.x1 - np.array([path(tt)[0] for tt in ref.t])


def _ct_text(ref: Reference | None) -> str:
    """One phrase on a continuous-time reference: crash or not, error after 5 s, reach time."""
    if ref is None:
        return "no continuous-time reference computed"
    e = ref_error(ref)
    m = ref.t >= TRANSIENT
    end = f"crash at {ref.crash_time:.3f} s" if ref.crash_time == ref.crash_time else "no crash"
    if ref.failure:
        end = f"solution stops at {ref.t[-1]:.3f} s (stiff solver: step size underflow)"
    err = f"max abs(e) after 5 s = {_fmt(float(np.abs(e[m]).max()))} rad" if m.any() else ""
    reach = f"reaches f = 0 at {_fmt(ref.reach_time)} s" if ref.reach_time == ref.reach_time else ""
    return "continuous time: " + ", ".join(x for x in (end, err, reach) if x)


def dt_table(runs: dict[tuple[str, float], Run], refs: dict[str, Reference]) -> str:
    """Markdown table: each controller at each ``dt``: end, error, reach time, command, vs CT."""
    lines = [
        "| controller | dt (s) | crashed at (s) | max abs(e), t >= 5 s | RMSE | reaches f = 0 at (s) "
        "| max abs(mu) (rad) | max abs(y - y_CT) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for (name, dt), r in sorted(runs.items(), key=lambda kv: (kv[0][0], -kv[0][1])):
        s = r.summary()
        ref = refs.get(name)
        vs = _fmt(compare_to_reference(r, ref)) if ref is not None else "-"
        lines.append(
            f"| {name} | {dt:g} | {_fmt(s['end_time'], 5) if r.crashed else 'no crash'} | "
            f"{_fmt(s['max_abs_error_after_5s'])} | {_fmt(s['rmse'])} | "
            f"{_fmt(s['reach_time'])} | {_fmt(s['max_abs_command'])} | {vs} |"
        )
    for name, ref in refs.items():
        ct = _fmt(ref.crash_time, 5) if ref.crash_time == ref.crash_time else "no crash"
        if ref.failure:
            ct = f"solver stops at {ref.t[-1]:.3f} s, no crash before"
        e = ref_error(ref)
        m = ref.t >= TRANSIENT
        kind = "Filippov" if name in FILIPPOV else "Radau"
        lines.append(
            f"| {name} (continuous, {kind}) | 0 | {ct} | "
            f"{_fmt(float(np.abs(e[m]).max()) if m.any() else math.nan)} | "
            f"{_fmt(float(np.sqrt(np.mean(e**2))))} | {_fmt(ref.reach_time)} | "
            f"{_fmt(float(np.abs(ref.mu).max()))} | 0 |"
        )
    return "\n".join(lines)


def _end(run: Run) -> str:
    return f"crash at {run.end_time:.3f} s" if run.crashed else "no crash"


def verdicts(
    runs: dict[tuple[str, float], Run], refs: dict[str, Reference], dt: float = 1e-3
) -> list[dict[str, str]]:
    """The paper's claims with a verdict and the measured numbers behind each.

    Sampled-data numbers are at ``dt`` (1 ms); ``refs`` adds the continuous-time ones.
    """
    r = {name: runs[(name, d)] for (name, d) in runs if d == dt}
    out: list[dict[str, str]] = []

    def add(claim: str, verdict: str, number: str) -> None:
        out.append({"claim": claim, "verdict": verdict, "measured": number})

    zg = r["zg"]
    ct = refs.get("zg")
    ct_txt = f"; continuous time (Radau): crash at {ct.crash_time:.3f} s" if ct else ""
    near = zg.crashed and 19.0 <= zg.end_time <= 21.5
    add(
        "Fig. 2: the ZG loop (11) crashes near t = 20 s",
        "confirmed" if near else "not reproduced",
        f"dt = {dt:g} s: crash (abs(x2) > 10 rad/s) at {zg.end_time:.3f} s{ct_txt}; phi0 dips "
        "to 10 at 20.28 s",
    )
    if ct is not None:
        th = theorem1_ratio(ct)
        add(
            "Theorem 1: the ZG lag abs(mu - mu*) is bounded by Theta/(nu phi0^2), largest where "
            "phi0 is smallest",
            "confirmed" if th["max_ratio"] <= 1.0 else "refuted",
            f"continuous time: max abs(E) / (Theta/(nu phi0^2)) = {th['max_ratio']:.3g} with "
            f"Theta = max abs(mu*') = {th['theta']:.3g} rad/s on [1 s, crash - 0.5 s]; largest lag "
            f"{th['max_lag']:.3g} rad at t = {th['t_max_lag']:.2f} s, where phi0 = "
            f"{th['phi0_at_max_lag']:.3g}; pointwise abs(E) = abs(mu*')/(nu phi0^2) to a median "
            f"ratio of {th['median_local_ratio']:.5f}",
        )
    a = r["azg"]
    a_ct = refs.get("azg")
    a_ok = not a.crashed and a.max_error_after() < 0.05
    add(
        "Theorem 2 / Fig. 3: adaptive ZG (15)-(16), default reading xi = c abs(b'f)/(phi0^2 f^2), "
        "does not crash and its error goes to zero",
        "confirmed" if a_ok else "refuted",
        f"dt = {dt:g} s: {_end(a)}"
        + ("" if a.crashed else f", max abs(e) after 5 s = {_fmt(a.max_error_after())} rad")
        + f"; {_ct_text(a_ct)}"
        + (f", {a_ct.switches} phases (the manifold is left {a_ct.switches // 2} times)"
           if a_ct else "")
        + ". The sliding condition c abs(b') >= abs(b' - phi0' mu) fails where phi0' mu is large: "
        "the proof's f' = phi0 mu' - b' drops phi0' mu",
    )  # fmt: skip
    if "azg-comp" in r:
        c = r["azg-comp"]
        c_ok = not c.crashed and c.max_error_after() < 0.05
        add(
            "Gap in the proofs: b' - phi0' mu in place of b' (azg-comp, not in the paper) restores "
            "Theorem 2",
            "confirmed" if c_ok else "refuted",
            f"dt = {dt:g} s: {_end(c)}, max abs(e) after 5 s = {_fmt(c.max_error_after())} rad "
            f"(the ZD sampled-data floor, {_fmt(r['zd'].max_error_after()) if 'zd' in r else '-'}"
            f" rad for ZD (8)); {_ct_text(refs.get('azg-comp'))}",
        )
    lin, ps, sh = r["azg"], r["azg-ps"], r["azg-sinh"]
    tl, tp, ts = lin.first_reach(), ps.first_reach(), sh.first_reach()
    ordered = ts < tp < tl
    cts = [refs.get(n) for n in ("azg", "azg-ps", "azg-sinh")]
    ct_reach = ""
    if all(x is not None for x in cts):
        ct_reach = "; continuous time: " + ", ".join(
            f"{n} {_fmt(x.reach_time)} s" for n, x in zip(("linear", "power-sigmoid", "sinh"), cts)
        )
    after = ", ".join(
        f"{n} {_end(x) if x.crashed else _fmt(x.max_error_after()) + ' rad'}"
        for n, x in (("linear", lin), ("power-sigmoid", ps), ("sinh", sh))
    )
    add(
        "Theorems 3-4 / Figs. 4-5: power-sigmoid and sinh converge faster than linear",
        "confirmed (reaching phase)" if ordered else "not as claimed",
        f"first landing on f = 0 from f(0) = -2 pi, dt = {dt:g} s: linear {_fmt(tl)} s, "
        f"power-sigmoid {_fmt(tp)} s, sinh {_fmt(ts)} s{ct_reach}. After the transient "
        f"(max abs(e), t >= 5 s), dt = {dt:g} s: {after}"
        + "".join(
            f"; {n}, {_ct_text(x)}"
            for n, x in (("power-sigmoid", cts[1]), ("sinh", cts[2]))
            if x is not None
        ),
    )
    if "azg-literal" in r:
        li = r["azg-literal"]
        li_ct = refs.get("azg-literal")
        add(
            "Eq. (16) as printed, xi = (c - b'f)/(phi0^2 f^2) (linear activation), versus the "
            "default reading",
            "sampled-data literal law fails" if li.crashed else "literal reading works",
            f"dt = {dt:g} s: literal {_end(li)} (first lands on f = 0 at "
            f"{_fmt(li.first_reach())} s), default {_end(a)}; literal, {_ct_text(li_ct)}, "
            "then slides on f = 0 (the singular -c/f term holds the manifold from both sides)",
        )
    if "zd" in r:
        z = r["zd"]
        add(
            "ZD (8), which divides by phi0 (the near singularity the paper avoids)",
            "works on this case (phi0 >= 10)" if not z.crashed else "crashes",
            f"dt = {dt:g} s: {_end(z)}, max abs(mu) = {_fmt(z.summary()['max_abs_command'])} rad, "
            f"max abs(e) after 5 s = {_fmt(z.max_error_after())} rad (first order in dt: "
            "the sampled-data floor)",
        )
    return out


def verdict_markdown(rows: list[dict[str, str]]) -> str:
    lines = ["| claim | verdict | measured |", "|---|---|---|"]
    lines += [f"| {r['claim']} | {r['verdict']} | {r['measured']} |" for r in rows]
    return "\n".join(lines)


# ---- figures ------------------------------------------------------------------------------------
def _axes_four(fig: Any) -> Any:
    return fig.subplots(2, 2)


def plot_run(run: Run, title: str, path: Path, ref: Reference | None = None) -> None:
    """The paper's four panels: (a) y and y_d, (b) error, (c) abs(error) log scale, (d) control."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 7), dpi=100)
    FigureCanvasAgg(fig)
    (a, b), (c, d) = _axes_four(fig)
    a.plot(run.t, run.yd, "k--", lw=1.2, label="desired $y_d$")
    a.plot(run.t, run.y, "C0", lw=1.0, label="output $y$")
    b.plot(run.t, run.error, "C1", lw=1.0)
    c.semilogy(run.t, np.maximum(np.abs(run.error), 1e-16), "C2", lw=0.8)
    d.plot(run.t, run.command, "C3", lw=0.8, label=r"$\mu$ (sampled)")
    if ref is not None:
        kind = "Filippov" if run.name in FILIPPOV else "Radau"
        label = f"continuous time ({kind})"
        a.plot(ref.t, ref.x1, "C4:", lw=1.2, label=label)
        b.plot(ref.t, ref_error(ref), "C4:", lw=1.2, label=label)
        c.semilogy(ref.t, np.maximum(np.abs(ref_error(ref)), 1e-16), "C4:", lw=1.0, label=label)
        d.plot(ref.t, ref.mu, "C4:", lw=1.2, label=label)
        for ax in (b, c, d):
            ax.legend(fontsize=8)
    a.legend(fontsize=8)
    end = f"crash at {run.end_time:.2f} s" if run.crashed else "no crash"
    for ax, lab in (
        (a, "(a) output and desired path"),
        (b, "(b) tracking error $y - y_d$ (rad)"),
        (c, "(c) |tracking error| (log scale)"),
        (d, r"(d) control input $\mu$ (rad)"),
    ):
        ax.set_title(lab, fontsize=9)
        ax.set_xlabel("t (s)", fontsize=8)
        ax.grid(alpha=0.3)
        ax.set_xlim(0.0, 40.0)
    c.set_ylim(bottom=1e-12)
    fig.suptitle(f"{title} - dt = {run.dt:g} s, {end}", fontsize=11)
    fig.tight_layout()
    atomic_write_with(path, lambda p: fig.savefig(p, format="png"))


def plot_overlay(runs: dict[str, Run], path: Path) -> None:
    """The controllers on one figure: abs(error) on a log scale and the control input."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 7), dpi=100)
    FigureCanvasAgg(fig)
    a, b = fig.subplots(2, 1, sharex=True)
    for i, (name, run) in enumerate(runs.items()):
        style = "--" if name not in FIGURES else "-"
        end = f" (crash {run.end_time:.2f} s)" if run.crashed else ""
        a.semilogy(
            run.t, np.maximum(np.abs(run.error), 1e-16), f"C{i}{style}", lw=0.8, label=name + end
        )
        b.plot(run.t, run.command, f"C{i}{style}", lw=0.8, label=name)
    a.set_title("|tracking error| (rad, log scale)", fontsize=9)
    b.set_title(r"control input $\mu$ (rad)", fontsize=9)
    a.set_ylim(bottom=1e-8)
    b.set_ylim(-30, 30)
    b.set_xlabel("t (s)")
    for ax in (a, b):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, ncol=3)
        ax.set_xlim(0.0, 40.0)
    fig.suptitle("Paper case (Sec. IV), dt = 1 ms: ZG and adaptive ZG compared", fontsize=11)
    fig.tight_layout()
    atomic_write_with(path, lambda p: fig.savefig(p, format="png"))


# ---- the whole reproduction ---------------------------------------------------------------------
def all_references(log: Any = print) -> dict[str, Reference]:
    """Every continuous-time reference: Radau for ZG, ZD, literal AZG; Filippov for the rest."""
    refs: dict[str, Reference] = {}
    for name in ("zg", "zd", "azg-literal", *FILIPPOV):
        t0 = time.process_time()
        if name in FILIPPOV:
            refs[name] = filippov_reference(name)
        else:
            refs[name] = continuous_reference(name)
        ref = refs[name]
        log(
            f"continuous {name}: crash {ref.crash_time:.4f}, reach {ref.reach_time:.4g}, "
            f"end {ref.t[-1]:.3f} {ref.failure} ({time.process_time() - t0:.1f} s CPU)"
        )
    return refs


def collect_runs(
    dts: Sequence[float] = (1e-2, 1e-3, 1e-4),
    agents: Sequence[str] = PAPER_AGENTS + EXTRA_AGENTS,
    log: Any = print,
) -> dict[tuple[str, float], Run]:
    """Sampled-data runs of ``agents`` on the paper case at each ``dt`` (keyed ``(name, dt)``)."""
    runs: dict[tuple[str, float], Run] = {}
    for dt in sorted(dts, reverse=True):
        for name in agents:
            runs[(name, dt)] = run_agent(name, dt=dt)
            log(f"{name:12s} dt={dt:g}: {runs[(name, dt)].summary()}")
    return runs


def rudder_limit_check(
    names: Sequence[str] = (*PAPER_AGENTS, "azg-comp"), rudder_max: float = 50.0
) -> dict[str, dict[str, Any]]:
    """The paper controllers at dt = 1 ms with the env's default rudder limit (50 rad)."""
    out = {}
    for n in names:
        r = run_agent(n, rudder_max=rudder_max)
        out[n] = {
            "crashed": r.crashed,
            "end_time": r.end_time,
            "clipped_steps": int(r.stats.get("clipped", 0)),
            "max_abs_error_after_5s": r.max_error_after(),
        }
    return out


def write_outputs(
    out_dir: str | Path,
    runs: dict[tuple[str, float], Run],
    refs: dict[str, Reference],
    extra: dict[str, Any] | None = None,
    log: Any = print,
) -> dict[str, Any]:
    """Figures (needs the dt = 1 ms runs of the four paper controllers), tables and summary."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for name, (fname, title) in FIGURES.items():
        plot_run(runs[(name, 1e-3)], title, out / fname, refs.get(name))
    overlay = {n: runs[(n, 1e-3)] for n in (*PAPER_AGENTS, "azg-comp") if (n, 1e-3) in runs}
    plot_overlay(overlay, out / "overlay.png")
    rows = verdicts(runs, refs)
    atomic_write_text(out / "verdicts.md", verdict_markdown(rows) + "\n")
    atomic_write_text(out / "dt_convergence.md", dt_table(runs, refs) + "\n")
    summary = {
        "runs": [r.summary() for r in runs.values()],
        "max_abs_command_before_crash": {
            f"{n}@{dt:g}": float(np.max(np.abs(r.command[r.t <= r.end_time - 0.1]), initial=0.0))
            for (n, dt), r in runs.items()
        },
        "continuous": {
            n: {
                "crash_time": r.crash_time,
                "reach_time": r.reach_time,
                "end_time": float(r.t[-1]),
                "max_abs_error_after_5s": float(
                    np.max(np.abs(ref_error(r)[r.t >= 5.0]), initial=0)
                ),
                "max_abs_mu": float(np.max(np.abs(r.mu))),
                "phases": r.switches,
                "failure": r.failure,
            }
            for n, r in refs.items()
        },
        "theorem1": theorem1_ratio(refs["zg"]) if "zg" in refs else None,
        "verdicts": rows,
        "rudder_max": RUDDER_MAX,
        **(extra or {}),
    }
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2, default=float) + "\n")
    log(
        f"wrote {out}/: {', '.join(f for f, _ in FIGURES.values())}, overlay.png, verdicts.md, "
        "dt_convergence.md, summary.json"
    )
    return summary


def reproduce(
    out_dir: str | Path = "results/paper",
    dts: Sequence[float] = (1e-2, 1e-3, 1e-4),
    agents: Sequence[str] = PAPER_AGENTS + EXTRA_AGENTS,
    continuous: bool = True,
    log: Any = print,
) -> dict[str, Any]:
    """Run everything and write the figures and tables under ``out_dir``; return the summary."""
    if not any(abs(d - 1e-3) < 1e-15 for d in dts):
        raise ValueError(f"dts={tuple(dts)!r}: must include 0.001 (the figures' interval)")
    missing = [n for n in PAPER_AGENTS if n not in agents]
    if missing:
        raise ValueError(
            f"agents must include the paper controllers {PAPER_AGENTS}; missing {missing}"
        )
    dts = [1e-3 if abs(d - 1e-3) < 1e-15 else float(d) for d in dts]
    runs = collect_runs(dts, agents, log)
    refs = all_references(log) if continuous else {}
    timing = time_paper_case()
    log(f"CPU seconds, paper case at dt = 1 ms: {timing} (total {sum(timing.values()):.2f})")
    limit = rudder_limit_check()
    log(f"with rudder_max = 50 rad: {limit}")
    extra = {
        "cpu_seconds_paper_case_dt_1ms": timing,
        "cpu_seconds_total": sum(timing.values()),
        "with_rudder_max_50": limit,
    }
    return write_outputs(out_dir, runs, refs, extra, log)


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``python -m agents.paper --out results/paper [--dts 0.01 0.001 0.0001]``."""
    p = argparse.ArgumentParser(
        prog="python -m agents.paper",
        description="Reproduce Fu et al. (2019), Sec. IV: Figs. 2-5, continuous-time "
        "references, the dt table and the verdict table of the paper's claims.",
    )
    p.add_argument("--out", default="results/paper", help="output folder (default results/paper)")
    p.add_argument(
        "--dts",
        type=float,
        nargs="+",
        default=[1e-2, 1e-3, 1e-4],
        help="control intervals of the dt table (s); must include 0.001",
    )
    p.add_argument(
        "--no-continuous", action="store_true", help="skip the continuous-time (Radau) references"
    )
    args = p.parse_args(argv)
    reproduce(args.out, dts=args.dts, continuous=not args.no_continuous)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
