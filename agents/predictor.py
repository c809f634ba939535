"""Predictor feedback for a command delay: ZD (8) at the state predicted across the delay.

With a command delay of ``d`` control intervals (the env's ``action_delay = d dt``) the command
issued at ``t_k`` acts on ``[t_k + d dt, t_k + (d + 1) dt]``. Predictor feedback applies the
delay-free law to the state the plant will have when the command takes effect (Smith, "Closer
control of loops with dead time", Chem. Eng. Progress 53, 1957, for linear plants; Krstic,
*Delay Compensation for Nonlinear, Adaptive, and PDE Systems*, Birkhauser 2009, for nonlinear
ones: ``U(t) = kappa(P(t))`` with ``P(t) = X(t + D)`` the model's state integrated from the
measured ``X(t)`` over the inputs already in flight). Here, in sampled form:

    P_k = x(t_k + d dt): from the measured (x1, x2) at t_k, the d commands in flight
          u_{k-d}, ..., u_{k-1} (held one interval each), integrated along the nominal model
          x1' = x2,  x2' = phi0(t) u + phi1 x2 + phi2 x2^3,  phi0(t_k + s) = phi0 + s phi0'
          (RK4, ``substeps`` per interval, 10 by default; ``phi0``, ``phi0'`` are info's nominal values at t_k);
    y_d(t_k + h) = y_d + h y_d' + h^2/2 y_d'' + h^3/6 y_d'''  (h = d dt; y_d', y_d'' likewise);
    u_k = b(P_k, y_d(t_k + h)) / phi0(t_k + h)       (ZD's b of eq. 12 at gain ``gamma``).

With the exact model and delay the loop is ZD's, ``d`` intervals late (plus ``d`` intervals of
zero rudder at the start, what the delay line holds). With ``d = 0`` it is ZD itself.

**Delay identification.** The delay is not told; the controller reads it from the applied rudder
the env reports (``info["rudder"]``, a rudder-angle indicator) against the commands it issued:
delay ``d`` is consistent with a step when the rudder applied over the last interval equals the
command of ``d`` intervals before it (``u_{k-1-d}``, zero before the first command). Candidates
``0 .. max_steps`` start consistent; each step drops the inconsistent ones; the estimate is the
smallest consistent one. When none is left (the delay changed, or something between command and
rudder changed it) the candidates restart from the ones the newest step allows. ``delay=S``
(seconds, whole intervals) fixes the assumed delay instead (no identification).

The predicted info row (:meth:`DelayPredictor.predict`) is what the law reads; the residual
learner ``ppo-delay`` (:mod:`agents.residual`) corrects this law through the same rows.
Needs a rudder that takes the command (no steering-gear lag or rate limit, angle actions): the
paper's case.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numba
import numpy as np

from ship_course_env.dynamics import yaw_acceleration

from .base import Agent, ScenarioNotSupported, check_number, info_matrix
from .laws import (
    T_PHI0,
    T_PHI0_DOT,
    T_PHI1,
    T_PHI2,
    T_RATE,
    T_REF,
    T_REF1,
    T_REF2,
    T_REF3,
    T_RUDDER,
    T_RUDDER_MAX,
    T_YAW,
    floored,
    limited_yaw,
    zd_b,
)

#: Largest identified or assumed delay, in control intervals.
MAX_STEPS = 1000
#: Rudder (fraction of ``rudder_max``) within which an applied rudder equals a command.
MATCH_TOL = 1e-6
_T = 0  # info column "t"


@numba.njit(cache=True)
def identify(
    rudder: np.ndarray, rudder_max: np.ndarray, hist: np.ndarray, cand: np.ndarray, est: np.ndarray
) -> None:
    """Drop the delay candidates the newest applied rudder rules out; ``est`` the smallest left.

    ``hist[i, m]`` is ship ``i``'s command (fraction of ``rudder_max``) of ``m + 1`` intervals
    ago; delay ``d`` is consistent when the applied rudder equals ``hist[i, d]``."""
    n, width = cand.shape
    for i in range(n):
        applied = rudder[i] / rudder_max[i] if rudder_max[i] != 0.0 else 0.0
        left = 0
        for d in range(width):
            if cand[i, d] and not abs(applied - hist[i, d]) <= MATCH_TOL:
                cand[i, d] = False
            left += cand[i, d]
        if left == 0:
            for d in range(width):
                cand[i, d] = abs(applied - hist[i, d]) <= MATCH_TOL
        est[i] = 0
        for d in range(width):
            if cand[i, d]:
                est[i] = d
                break


@numba.njit(cache=True, inline="always")
def _x2_dot(x2: float, u: float, phi0: float, phi1: float, phi2: float) -> float:
    return yaw_acceleration(x2, u, phi0, phi1, phi2, 0.0)


@numba.njit(cache=True)
def predict_rows(
    info: np.ndarray, hist: np.ndarray, est: np.ndarray, dt: float, substeps: int, out: np.ndarray
) -> None:
    """``out[i]``: ship ``i``'s info row moved ``est[i]`` intervals ahead (module docstring)."""
    for i in range(info.shape[0]):
        row, o = info[i], out[i]
        for c in range(row.shape[0]):
            o[c] = row[c]
        d = est[i]
        if d <= 0:
            continue
        x1, x2 = row[T_YAW], row[T_RATE]
        phi0, phi0d, phi1, phi2 = row[T_PHI0], row[T_PHI0_DOT], row[T_PHI1], row[T_PHI2]
        h = dt / substeps
        s = 0.0
        for j in range(d):
            u = hist[i, d - 1 - j] * row[T_RUDDER_MAX]
            for _ in range(substeps):
                p0, pm, p1 = phi0 + phi0d * s, phi0 + phi0d * (s + 0.5 * h), phi0 + phi0d * (s + h)
                k1x, k1v = x2, _x2_dot(x2, u, p0, phi1, phi2)
                v2 = x2 + 0.5 * h * k1v
                k2x, k2v = v2, _x2_dot(v2, u, pm, phi1, phi2)
                v3 = x2 + 0.5 * h * k2v
                k3x, k3v = v3, _x2_dot(v3, u, pm, phi1, phi2)
                v4 = x2 + h * k3v
                k4x, k4v = v4, _x2_dot(v4, u, p1, phi1, phi2)
                x1 += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
                x2 += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
                s += h
        if not (math.isfinite(x1) and math.isfinite(x2)):
            continue  # a prediction that escaped: the measured row (no NaN reaches the law)
        H = d * dt
        y0, y1, y2, y3 = row[T_REF], row[T_REF1], row[T_REF2], row[T_REF3]
        o[_T] = row[_T] + H
        o[T_YAW], o[T_RATE] = x1, x2
        o[T_REF] = y0 + H * y1 + 0.5 * H * H * y2 + H * H * H / 6.0 * y3
        o[T_REF1] = y1 + H * y2 + 0.5 * H * H * y3
        o[T_REF2] = y2 + H * y3
        o[T_PHI0] = phi0 + H * phi0d
        o[T_RUDDER] = hist[i, 0] * row[T_RUDDER_MAX]


@numba.njit(cache=True)
def zd_commands(
    info: np.ndarray, gamma: float, error_limit: float, phi0_floor: float, out: np.ndarray
) -> None:
    """ZD's rudder action (fraction of ``rudder_max``, clipped) at every row: the expression of
    the residual law's base (``agents.residual``, action 0), so ``ppo-delay``'s base is this."""
    for i in range(info.shape[0]):
        row = info[i]
        x1 = limited_yaw(row[T_YAW], row[T_REF], error_limit)
        b = zd_b(
            x1, row[T_RATE], row[T_PHI0], row[T_PHI1], row[T_PHI2], row[T_REF], row[T_REF1],
            row[T_REF2], gamma,
        )  # fmt: skip
        frac = b / floored(row[T_PHI0], phi0_floor) / row[T_RUDDER_MAX]
        if not math.isfinite(frac):
            frac = 0.0
        out[i] = min(max(frac, -1.0), 1.0)


@numba.njit(cache=True)
def record(hist: np.ndarray, actions: np.ndarray) -> None:
    """Shift every ship's command history and add the commands just issued (float32-rounded,
    clipped to [-1, 1]: what the env applies)."""
    for i in range(hist.shape[0]):
        for m in range(hist.shape[1] - 1, 0, -1):
            hist[i, m] = hist[i, m - 1]
        a = min(max(actions[i], -1.0), 1.0)
        hist[i, 0] = float(np.float32(a)) if math.isfinite(a) else 0.0


class DelayPredictor:
    """Per-ship command history, delay candidates and the predicted info rows.

    ``max_steps``: the largest delay identified (control intervals); ``fixed``: an assumed delay
    in intervals (no identification), or ``None``. Call :meth:`predict` once per step before the
    law and :meth:`record` with the actions sent.
    """

    def __init__(
        self, n: int, dt: float, max_steps: int = 10, substeps: int = 10, fixed: int | None = None
    ) -> None:
        for name, v in (("max_steps", max_steps), ("substeps", substeps)):
            if (
                isinstance(v, bool)
                or not isinstance(v, (int, np.integer))
                or not 0 <= v <= MAX_STEPS
            ):
                raise ValueError(f"predictor {name}={v!r}: must be an integer in [0, {MAX_STEPS}]")
        if substeps < 1:
            raise ValueError(f"predictor substeps={substeps!r}: must be an integer >= 1")
        self.dt, self.substeps = float(dt), int(substeps)
        self.fixed = None if fixed is None else int(fixed)
        width = (self.fixed if self.fixed is not None else int(max_steps)) + 1
        self.hist = np.zeros((n, width))
        self.cand = np.ones((n, width), dtype=np.bool_)
        self.est = np.zeros(n, dtype=np.int64)
        self._rows = np.zeros((n, 0))

    def restart(self, rows: Any = slice(None)) -> None:
        """New episodes on ``rows``: no commands yet, every delay a candidate."""
        self.hist[rows] = 0.0
        self.cand[rows] = True
        self.est[rows] = 0 if self.fixed is None else self.fixed

    def predict(self, info: np.ndarray) -> np.ndarray:
        """The info matrix ``(n, N_INFO)`` predicted across each ship's delay (a new array;
        calling it again on the same ``info`` gives the same rows)."""
        info = np.ascontiguousarray(info, dtype=np.float64)
        if self.fixed is None:
            identify(info[:, T_RUDDER], info[:, T_RUDDER_MAX], self.hist, self.cand, self.est)
        else:
            self.est[:] = self.fixed
        if self._rows.shape != info.shape:
            self._rows = np.zeros_like(info)
        predict_rows(info, self.hist, self.est, self.dt, self.substeps, self._rows)
        return self._rows.copy()

    def record(self, actions: np.ndarray) -> None:
        """The actions ``(n,)`` sent this step."""
        record(self.hist, np.ascontiguousarray(actions, dtype=np.float64).reshape(-1))

    def take_rows(self, rows: np.ndarray) -> None:
        """Keep ``rows`` only."""
        self.hist, self.cand, self.est = (
            self.hist[rows].copy(),
            self.cand[rows].copy(),
            self.est[rows].copy(),
        )


def check_plant(env: gym.Env | gym.vector.VectorEnv, who: str) -> None:
    """:class:`~agents.base.ScenarioNotSupported` unless the rudder takes the command (what the
    identification reads)."""
    s = env.unwrapped.scenario
    if s.action_mode != "angle" or s.servo_time_constant > 0.0 or math.isfinite(s.rudder_rate_max):
        raise ScenarioNotSupported(
            f"{who} needs a rudder that takes the command (action_mode='angle', no steering gear "
            f"lag or rate limit): scenario {s.name!r} has action_mode={s.action_mode!r}, "
            f"servo_time_constant={s.servo_time_constant}, rudder_rate_max={s.rudder_rate_max}"
        )


def fixed_steps(delay: float | None, dt: float) -> int | None:
    """An assumed delay in seconds as whole control intervals (``None``: identify it)."""
    if delay is None:
        return None
    v = check_number("delay", delay, 0.0, MAX_STEPS * dt, low_open=False)
    steps = round(v / dt)
    if abs(steps * dt - v) > 1e-9 * max(1.0, v):
        raise ValueError(f"delay={delay!r}: must be a whole number of control intervals ({dt} s)")
    return int(steps)


class PredictorAgent(Agent):
    """ZD (8) at the state predicted across the identified command delay (module docstring).

    Parameters: ``gamma`` (ZD's gain, default 250), ``error_limit`` (ZD's heading-error clip, rad,
    default 0.004; 0 none: with both defaults the residual learners' base law,
    ``zd:gamma=250,error_limit=0.004``, when there is no delay), ``max_steps`` (largest delay identified, control intervals, default 10),
    ``delay`` (seconds: an assumed delay, no identification), ``substeps`` (RK4 steps per
    interval, 10), ``phi0_floor`` (ZD's rule, 1e-6).
    """

    name = "predictor"
    uses_model = True
    supports_batch = True

    def __init__(
        self,
        env: gym.Env | gym.vector.VectorEnv,
        gamma: float = 250.0,
        error_limit: float = 0.004,
        max_steps: int = 10,
        delay: float | None = None,
        substeps: int = 10,
        phi0_floor: float = 1e-6,
    ) -> None:
        super().__init__(env)
        check_plant(env, "predictor")
        self.gamma = check_number("gamma", gamma, 0.0, 1e4)
        self.error_limit = check_number("error_limit", error_limit, 0.0, 10.0, low_open=False)
        self.phi0_floor = check_number("phi0_floor", phi0_floor, 0.0, 1e3)
        self.max_steps, self.substeps = max_steps, substeps
        self.fixed = fixed_steps(delay, self.dt)
        self.predictor = DelayPredictor(self.num_envs, self.dt, max_steps, substeps, self.fixed)
        self._out = np.zeros(self.num_envs)

    def reset(self) -> None:
        """New episode on every ship: no commands in flight, every delay a candidate."""
        super().reset()
        self.predictor.restart()

    @property
    def delay_estimate(self) -> np.ndarray:
        """The delay (control intervals) each ship's last command was predicted across."""
        return self.predictor.est.copy()

    def act(self, observation: np.ndarray, info: Mapping[str, Any]) -> np.ndarray:
        """ZD's command at the predicted row: ``(1,)`` single, ``(n, 1)`` batched."""
        rows = self.predictor.predict(info_matrix(info, self.num_envs))
        zd_commands(rows, self.gamma, self.error_limit, self.phi0_floor, self._out)
        actions = self._out.astype(np.float32)
        self.predictor.record(actions)
        return self._shape(actions)
