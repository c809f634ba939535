"""The dynamics core: the one copy of the ship equations.

Norrbin model in the paper's state form (3), with an additive yaw disturbance ``d``::

    x1' = x2
    x2' = phi0(t) * mu + phi1 * x2 + phi2 * x2**3 + d(t)

``mu`` is the applied rudder angle. An optional steering gear turns the command into ``mu``:
saturation at ``rudder_max``, a first-order servo ``mu' = (u - mu) / servo_tau`` and a rate limit
``|mu'| <= rudder_rate_max`` (or, in rate mode, the command is the rudder rate itself). Because the
command is held over a control interval, the actuator has an exact piecewise solution
(:func:`rudder_at`: a ramp at the rate limit, then the servo's exponential); the ship and the wave
filter are integrated with classic RK4 over ``substeps`` fixed internal steps.

Everything is compiled with numba and written per ship; :func:`advance` loops over a batch, so the
single env (a batch of one), the vector env, the controllers (through :func:`yaw_acceleration`)
and the scipy reference solver (:mod:`ship_course_env.reference`) all run this code.

State layout of one ship (``STATE_SIZE`` floats): ``[yaw, yaw_rate, rudder, wave_pos, wave_vel]``.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .schedules import phi0_at

YAW, YAW_RATE, RUDDER, WAVE_POS, WAVE_VEL = range(5)
STATE_SIZE = 5


@numba.njit(cache=True, inline="always")
def yaw_acceleration(
    yaw_rate: float, rudder: float, phi0: float, phi1: float, phi2: float, disturbance: float
) -> float:
    """Right-hand side of ``x2'`` in eq. (3): ``phi0 mu + phi1 x2 + phi2 x2^3 + d``."""
    return phi0 * rudder + phi1 * yaw_rate + phi2 * yaw_rate * yaw_rate * yaw_rate + disturbance


@numba.njit(cache=True, inline="always")
def servo_rate(rudder: float, target: float, servo_tau: float, rate_limit: float) -> float:
    """Steering-gear ODE ``mu' = sat((target - mu) / servo_tau, +-rate_limit)`` (for the reference solver)."""
    if servo_tau > 0.0:
        rate = (target - rudder) / servo_tau
    else:
        # No servo: the gear moves at its rate limit until it reaches the target.
        diff = target - rudder
        rate = 0.0 if diff == 0.0 else math.copysign(rate_limit, diff)
    return min(max(rate, -rate_limit), rate_limit)


@numba.njit(cache=True, inline="always")
def rudder_target(
    action: float,
    rudder0: float,
    rudder_max: float,
    rate_mode: bool,
    rate_scale: float,
    rate_limit: float,
) -> float:
    """Angle mode: the commanded angle ``clip(action * rudder_max)``. Rate mode: the commanded rate."""
    if rate_mode:
        return min(max(action * rate_scale, -rate_limit), rate_limit)
    return min(max(action * rudder_max, -rudder_max), rudder_max)


@numba.njit(cache=True, inline="always")
def rudder_at(
    tau: float,
    rudder0: float,
    target: float,
    rudder_max: float,
    servo_tau: float,
    rate_limit: float,
    rate_mode: bool,
) -> float:
    """Exact rudder angle ``tau`` seconds into a control interval with the command held.

    Angle mode with a servo: a ramp at ``rate_limit`` while the servo would exceed it (until
    ``|target - mu| = rate_limit * servo_tau``), then ``target - (target - mu_k) exp(-(tau - t_k)/servo_tau)``.
    Rate mode: ``clip(mu_0 + target * tau, +-rudder_max)``.
    """
    if rate_mode:
        return min(max(rudder0 + target * tau, -rudder_max), rudder_max)
    diff = target - rudder0
    if diff == 0.0:
        return target
    sign = 1.0 if diff > 0.0 else -1.0
    gap = abs(diff)
    if servo_tau > 0.0:
        if gap > rate_limit * servo_tau:
            t_kink = (gap - rate_limit * servo_tau) / rate_limit
            if tau <= t_kink:
                return rudder0 + sign * rate_limit * tau
            return target - sign * rate_limit * servo_tau * math.exp(-(tau - t_kink) / servo_tau)
        return target - diff * math.exp(-tau / servo_tau)
    if math.isinf(rate_limit):
        return target
    return rudder0 + sign * min(rate_limit * tau, gap)


@numba.njit(cache=True, inline="always")
def _derivatives(
    t: float,
    yaw_rate: float,
    wave_pos: float,
    wave_vel: float,
    rudder: float,
    phi0_kind: int,
    phi0_par: np.ndarray,
    gain_phi0: float,
    phi1: float,
    phi2: float,
    wind: float,
    wave_omega: float,
    wave_damping: float,
    wave_input: float,
) -> tuple[float, float, float, float]:
    phi0 = gain_phi0 * phi0_at(phi0_kind, phi0_par, t)[0]
    acc = yaw_acceleration(yaw_rate, rudder, phi0, phi1, phi2, wind + wave_vel)
    wave_acc = -wave_omega * wave_omega * wave_pos - 2.0 * wave_damping * wave_omega * wave_vel
    return yaw_rate, acc, wave_vel, wave_acc + wave_input


@numba.njit(cache=True)
def advance_one(
    state: np.ndarray,
    t0: float,
    dt: float,
    substeps: int,
    action: float,
    phi0_kind: int,
    phi0_par: np.ndarray,
    plant_gain: np.ndarray,
    phi1: float,
    phi2: float,
    rudder_max: float,
    rate_limit: float,
    servo_tau: float,
    rate_mode: bool,
    rate_scale: float,
    wind: float,
    wave_omega: float,
    wave_damping: float,
    wave_input: float,
    crash_rate: float,
) -> float:
    """Advance one ship by ``dt`` in place; return the crash time, or NaN if it did not crash.

    A crash (``|yaw_rate| > crash_rate`` or a non-finite value) is detected after each RK4
    substep; the state is then left at the last finite substep, so nothing overflows.
    """
    h = dt / substeps
    rudder0 = state[RUDDER]
    target = rudder_target(action, rudder0, rudder_max, rate_mode, rate_scale, rate_limit)
    p1 = plant_gain[1] * phi1
    p2 = plant_gain[2] * phi2
    g0 = plant_gain[0]
    x1, x2, w1, w2 = state[YAW], state[YAW_RATE], state[WAVE_POS], state[WAVE_VEL]
    for k in range(substeps):
        tau = k * h
        t = t0 + tau
        mu_a = rudder_at(tau, rudder0, target, rudder_max, servo_tau, rate_limit, rate_mode)
        mu_b = rudder_at(
            tau + 0.5 * h, rudder0, target, rudder_max, servo_tau, rate_limit, rate_mode
        )
        mu_c = rudder_at(tau + h, rudder0, target, rudder_max, servo_tau, rate_limit, rate_mode)
        a1, a2, a3, a4 = _derivatives(
            t,
            x2,
            w1,
            w2,
            mu_a,
            phi0_kind,
            phi0_par,
            g0,
            p1,
            p2,
            wind,
            wave_omega,
            wave_damping,
            wave_input,
        )
        b1, b2, b3, b4 = _derivatives(
            t + 0.5 * h,
            x2 + 0.5 * h * a2,
            w1 + 0.5 * h * a3,
            w2 + 0.5 * h * a4,
            mu_b,
            phi0_kind,
            phi0_par,
            g0,
            p1,
            p2,
            wind,
            wave_omega,
            wave_damping,
            wave_input,
        )
        c1, c2, c3, c4 = _derivatives(
            t + 0.5 * h,
            x2 + 0.5 * h * b2,
            w1 + 0.5 * h * b3,
            w2 + 0.5 * h * b4,
            mu_b,
            phi0_kind,
            phi0_par,
            g0,
            p1,
            p2,
            wind,
            wave_omega,
            wave_damping,
            wave_input,
        )
        d1, d2, d3, d4 = _derivatives(
            t + h,
            x2 + h * c2,
            w1 + h * c3,
            w2 + h * c4,
            mu_c,
            phi0_kind,
            phi0_par,
            g0,
            p1,
            p2,
            wind,
            wave_omega,
            wave_damping,
            wave_input,
        )
        n1 = x1 + h / 6.0 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
        n2 = x2 + h / 6.0 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
        if not (math.isfinite(n1) and math.isfinite(n2)) or abs(n2) > crash_rate:
            state[YAW], state[YAW_RATE], state[WAVE_POS], state[WAVE_VEL] = x1, x2, w1, w2
            state[RUDDER] = mu_a
            return t
        x1, x2 = n1, n2
        w1 = w1 + h / 6.0 * (a3 + 2.0 * b3 + 2.0 * c3 + d3)
        w2 = w2 + h / 6.0 * (a4 + 2.0 * b4 + 2.0 * c4 + d4)
    state[YAW], state[YAW_RATE], state[WAVE_POS], state[WAVE_VEL] = x1, x2, w1, w2
    state[RUDDER] = rudder_at(dt, rudder0, target, rudder_max, servo_tau, rate_limit, rate_mode)
    return math.nan


@numba.njit(cache=True)
def advance(
    state: np.ndarray,
    t0: np.ndarray,
    dt: float,
    substeps: int,
    action: np.ndarray,
    phi0_kind: np.ndarray,
    phi0_par: np.ndarray,
    plant_gain: np.ndarray,
    phi1: np.ndarray,
    phi2: np.ndarray,
    rudder_max: np.ndarray,
    rate_limit: np.ndarray,
    servo_tau: np.ndarray,
    rate_mode: bool,
    rate_scale: np.ndarray,
    wind: np.ndarray,
    wave_omega: np.ndarray,
    wave_damping: np.ndarray,
    wave_input: np.ndarray,
    crash_rate: np.ndarray,
    crash_time: np.ndarray,
) -> None:
    """Advance a batch of ships (row ``i`` of every array) by ``dt``; write crash times (or NaN)."""
    for i in range(state.shape[0]):
        crash_time[i] = advance_one(
            state[i],
            t0[i],
            dt,
            substeps,
            action[i],
            phi0_kind[i],
            phi0_par[i],
            plant_gain[i],
            phi1[i],
            phi2[i],
            rudder_max[i],
            rate_limit[i],
            servo_tau[i],
            rate_mode,
            rate_scale[i],
            wind[i],
            wave_omega[i],
            wave_damping[i],
            wave_input[i],
            crash_rate[i],
        )
