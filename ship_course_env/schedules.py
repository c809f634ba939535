"""Rudder-gain schedules ``phi0(t)`` with their time derivatives.

Each schedule is a small frozen dataclass that encodes itself as ``(kind, params)`` so that the
compiled dynamics core (and the batched env, where every ship may have its own schedule) can
evaluate it without Python objects. :func:`phi0_at` is the one implementation of the formulas.

| kind | class            | ``phi0(t)``                                                       |
|------|------------------|-------------------------------------------------------------------|
| 0    | PaperSinusoid    | ``level * (sin(omega t - phase) + offset)`` (paper, Sec. IV)       |
| 1    | ConstantGain     | ``value``                                                         |
| 2    | SlowDown         | ``value * (U(t)/U0)^2``, ``U`` a C1 cosine ramp ``U0 -> U1``        |

The slow-down schedule is Nomoto scaling (``K = K' U/L``, ``T = T' L/U``, so ``K/T ~ U^2``): a ship
that slows from ``U0`` to ``U1 = U0/10`` loses two orders of magnitude of rudder authority.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numba
import numpy as np

PAPER, CONSTANT, SLOWDOWN = 0, 1, 2
N_PARAMS = 4
#: Sampling of ``[0, horizon]`` for :meth:`Phi0Schedule.min_max` (the paper's dips to 10 are
#: found to 0.1 % on a 40 s horizon).
GRID_POINTS = 801
_GRIDS: dict[float, np.ndarray] = {}


def _grid(horizon: float) -> np.ndarray:
    grid = _GRIDS.get(horizon)
    if grid is None:
        grid = _GRIDS[horizon] = np.linspace(0.0, horizon, GRID_POINTS)
    return grid


@numba.njit(cache=True, inline="always")
def phi0_at(kind: int, params: np.ndarray, t: float) -> tuple[float, float]:
    """Return ``(phi0(t), dphi0/dt(t))`` for a schedule encoded as ``(kind, params)``."""
    if kind == PAPER:
        level, omega, phase, offset = params[0], params[1], params[2], params[3]
        arg = omega * t - phase
        return level * (math.sin(arg) + offset), level * omega * math.cos(arg)
    if kind == SLOWDOWN:
        value, speed_ratio, t_start, duration = params[0], params[1], params[2], params[3]
        # U(t)/U0 = 1 - (1 - ratio) * s(tau), s a C1 cosine ramp from 0 to 1 over the manoeuvre.
        tau = (t - t_start) / duration
        if tau <= 0.0:
            return value, 0.0
        if tau >= 1.0:
            return value * speed_ratio * speed_ratio, 0.0
        s = 0.5 * (1.0 - math.cos(math.pi * tau))
        s_dot = 0.5 * math.pi * math.sin(math.pi * tau) / duration
        u = 1.0 - (1.0 - speed_ratio) * s
        u_dot = -(1.0 - speed_ratio) * s_dot
        return value * u * u, 2.0 * value * u * u_dot
    return params[0], 0.0


class Phi0Schedule:
    """Base class: a ``phi0(t)`` schedule with an analytic derivative."""

    kind: int = -1

    def params(self) -> np.ndarray:
        raise NotImplementedError

    def __call__(self, t: float) -> tuple[float, float]:
        """``(phi0, phi0_dot)`` at time ``t`` (seconds)."""
        return phi0_at(self.kind, self.params(), float(t))

    def min_max(self, horizon: float) -> tuple[float, float]:
        """Smallest and largest ``phi0`` on ``[0, horizon]``, sampled at ``GRID_POINTS`` instants:
        the values the env reports in ``info`` and the ship controllers' gains are scaled by."""
        return phi0_extremes(self.kind, self.params(), _grid(horizon))

    def shifted(self, t0: float) -> Phi0Schedule:
        """The same schedule with its clock advanced by ``t0``: ``shifted(t0)(t) == self(t + t0)``
        (an episode that starts ``t0`` seconds into the schedule)."""
        raise NotImplementedError


@dataclass(frozen=True)
class PaperSinusoid(Phi0Schedule):
    """``phi0 = level (sin(omega t - phase) + offset)``; the paper uses 1000, 1, 3, 1.01."""

    level: float = 1000.0
    omega: float = 1.0
    phase: float = 3.0
    offset: float = 1.01
    kind = PAPER

    def params(self) -> np.ndarray:
        return np.array([self.level, self.omega, self.phase, self.offset], dtype=np.float64)

    def shifted(self, t0: float) -> PaperSinusoid:
        return self if t0 == 0.0 else replace(self, phase=self.phase - self.omega * t0)


@dataclass(frozen=True)
class ConstantGain(Phi0Schedule):
    """``phi0 = value`` (a ship at constant speed)."""

    value: float = 1.0
    kind = CONSTANT

    def params(self) -> np.ndarray:
        return np.array([self.value, 0.0, 0.0, 0.0], dtype=np.float64)

    def shifted(self, t0: float) -> ConstantGain:
        return self


@dataclass(frozen=True)
class SlowDown(Phi0Schedule):
    """A ship slowing from ``U0`` to ``speed_ratio * U0`` between ``t_start`` and ``t_start + duration``.

    ``value`` is ``phi0 = K/T`` at the initial speed; Nomoto scaling makes ``phi0 ~ U^2``.
    """

    value: float = 1.0
    speed_ratio: float = 0.1
    t_start: float = 50.0
    duration: float = 300.0
    kind = SLOWDOWN

    def params(self) -> np.ndarray:
        return np.array(
            [self.value, self.speed_ratio, self.t_start, self.duration], dtype=np.float64
        )

    def shifted(self, t0: float) -> SlowDown:
        # A start inside (or after) the manoeuvre: t_start may become negative, which the
        # formula handles (tau > 0 from the first step).
        return self if t0 == 0.0 else replace(self, t_start=self.t_start - t0)


@numba.njit(cache=True)
def phi0_extremes(kind: int, params: np.ndarray, grid: np.ndarray) -> tuple[float, float]:
    """Smallest and largest ``phi0`` over the instants of ``grid`` (compiled: a reset would
    otherwise spend about 1 ms in Python calls)."""
    lo, hi = math.inf, -math.inf
    for t in grid:
        v = phi0_at(kind, params, t)[0]
        lo, hi = min(lo, v), max(hi, v)
    return lo, hi
