"""Desired heading paths ``y_d(t)`` with analytic derivatives up to the third.

The adaptive ZG controller needs ``y_d'''`` (through ``b'``), so every path here is smooth enough
and gives ``(y_d, y_d', y_d'', y_d''')`` in closed form. Paths encode as ``(kind, params)`` for the
compiled core; :func:`reference_at` is the one implementation of the formulas.

| kind | class         | ``y_d(t)``                                                                  |
|------|---------------|-----------------------------------------------------------------------------|
| 0    | MultiSine     | ``bias + sum_k A_k sin(w_k t + p_k)``, up to three terms (paper: ``sin(0.2 pi t)``) |
| 1    | CourseChanges | heading steps ``dpsi_k`` at ``t_k`` through the reference model ``w^3/(s+w)^3`` |

The course-change path is the step response of a critically damped third-order reference model
(Fossen's, with ``zeta = 1``), summed over the steps: the classic way to turn an operator's new
heading into a path a ship can follow.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numba
import numpy as np

MULTISINE, COURSE_CHANGES = 0, 1
MAX_SINES = 3
MAX_STEPS = 8
N_PARAMS = 1 + 2 * MAX_STEPS + 1  # course changes: omega, t_k..., dpsi_k..., initial heading


@numba.njit(cache=True)
def reference_at(kind: int, params: np.ndarray, t: float) -> tuple[float, float, float, float]:
    """Return ``(y_d, y_d', y_d'', y_d''')`` at time ``t`` for a path ``(kind, params)``."""
    if kind == MULTISINE:
        y, y1, y2, y3 = params[9], 0.0, 0.0, 0.0
        for k in range(MAX_SINES):
            amp, omega, phase = params[3 * k], params[3 * k + 1], params[3 * k + 2]
            if amp == 0.0:
                continue
            s = math.sin(omega * t + phase)
            c = math.cos(omega * t + phase)
            y += amp * s
            y1 += amp * omega * c
            y2 -= amp * omega * omega * s
            y3 -= amp * omega * omega * omega * c
        return y, y1, y2, y3
    omega = params[0]
    y, y1, y2, y3 = params[1 + 2 * MAX_STEPS], 0.0, 0.0, 0.0
    for k in range(MAX_STEPS):
        t_k, dpsi = params[1 + k], params[1 + MAX_STEPS + k]
        tau = t - t_k
        if dpsi == 0.0 or tau <= 0.0:
            continue
        # Step response of w^3/(s+w)^3 and its first three derivatives.
        x = omega * tau
        e = math.exp(-x)
        y += dpsi * (1.0 - e * (1.0 + x + 0.5 * x * x))
        y1 += dpsi * omega * 0.5 * x * x * e
        y2 += dpsi * omega * omega * e * (x - 0.5 * x * x)
        y3 += dpsi * omega * omega * omega * e * (1.0 - 2.0 * x + 0.5 * x * x)
    return y, y1, y2, y3


class ReferencePath:
    """Base class: a desired heading with analytic derivatives."""

    kind: int = -1

    def params(self) -> np.ndarray:
        raise NotImplementedError

    def __call__(self, t: float) -> tuple[float, float, float, float]:
        """``(y_d, y_d', y_d'', y_d''')`` at time ``t`` (seconds)."""
        return reference_at(self.kind, self.params(), float(t))

    def shifted(self, t0: float) -> ReferencePath:
        """The same path with its clock advanced by ``t0``: ``shifted(t0)(t) == self(t + t0)``."""
        raise NotImplementedError


@dataclass(frozen=True)
class MultiSine(ReferencePath):
    """``bias + sum A_k sin(omega_k t + phase_k)``; the paper's path is ``MultiSine((1.0,), (0.2*pi,))``."""

    amplitudes: tuple[float, ...] = (1.0,)
    omegas: tuple[float, ...] = (0.2 * math.pi,)
    phases: tuple[float, ...] = (0.0,)
    bias: float = 0.0
    kind = MULTISINE

    def __post_init__(self) -> None:
        n = len(self.amplitudes)
        if not 1 <= n <= MAX_SINES or len(self.omegas) != n:
            raise ValueError(
                f"MultiSine: amplitudes and omegas need 1 to {MAX_SINES} entries of equal length"
            )
        if len(self.phases) not in (n, 1):
            raise ValueError("MultiSine: phases needs one entry per amplitude")

    def params(self) -> np.ndarray:
        p = np.zeros(N_PARAMS)
        phases = (
            self.phases
            if len(self.phases) == len(self.amplitudes)
            else self.phases * len(self.amplitudes)
        )
        for k, (a, w, ph) in enumerate(zip(self.amplitudes, self.omegas, phases)):
            p[3 * k : 3 * k + 3] = a, w, ph
        p[9] = self.bias
        return p

    def shifted(self, t0: float) -> MultiSine:
        if t0 == 0.0:
            return self
        phases = self.phases * (len(self.amplitudes) // len(self.phases))
        return replace(self, phases=tuple(p + w * t0 for p, w in zip(phases, self.omegas)))

    def scales(self) -> tuple[float, float, float]:
        """Heading, rate and acceleration scales (sums of the terms' peaks)."""
        h = sum(abs(a) for a in self.amplitudes) + abs(self.bias)
        r = sum(abs(a * w) for a, w in zip(self.amplitudes, self.omegas))
        acc = sum(abs(a * w * w) for a, w in zip(self.amplitudes, self.omegas))
        return h, r, acc


@dataclass(frozen=True)
class CourseChanges(ReferencePath):
    """Heading steps ``headings[k] - headings[k-1]`` at ``times[k]`` shaped by ``w^3/(s+w)^3``."""

    times: tuple[float, ...] = (10.0, 110.0, 210.0, 310.0)
    headings: tuple[float, ...] = (0.35, -0.35, 0.17, 0.0)
    omega: float = 0.1
    initial: float = 0.0
    kind = COURSE_CHANGES

    def __post_init__(self) -> None:
        if len(self.times) != len(self.headings) or not 1 <= len(self.times) <= MAX_STEPS:
            raise ValueError(f"CourseChanges: 1 to {MAX_STEPS} times with one heading each")
        if self.omega <= 0:
            raise ValueError("CourseChanges: omega must be > 0")
        if any(b < a for a, b in zip(self.times, self.times[1:])):
            # The kernel applies the steps in order: unsorted times would steer to headings
            # that are never listed.
            raise ValueError(f"CourseChanges: times={self.times!r} must be in increasing order")

    def params(self) -> np.ndarray:
        p = np.zeros(N_PARAMS)
        p[0] = self.omega
        previous = self.initial
        for k, (t_k, h) in enumerate(zip(self.times, self.headings)):
            p[1 + k] = t_k
            p[1 + MAX_STEPS + k] = h - previous
            previous = h
        p[1 + 2 * MAX_STEPS] = self.initial
        return p

    def shifted(self, t0: float) -> CourseChanges:
        # Steps before the new origin get negative times: their responses are already under way.
        return self if t0 == 0.0 else replace(self, times=tuple(t - t0 for t in self.times))

    def scales(self) -> tuple[float, float, float]:
        """Heading, rate and acceleration scales of the largest step."""
        steps = np.abs(np.diff(np.concatenate([[self.initial], self.headings])))
        h = max(float(np.max(np.abs(np.concatenate([[self.initial], self.headings])))), 1e-3)
        big = max(float(steps.max()), 1e-3)
        # Peaks of the step response derivatives: 2 e^-2 w (at x=2) and ~0.24 w^2.
        return h, big * self.omega * 2.0 * math.exp(-2.0), big * self.omega**2 * 0.25
