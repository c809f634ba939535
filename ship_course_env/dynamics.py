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

from .schedules import PAPER, phi0_at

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


# Ships integrated side by side: one ship's RK4 stages form a serial chain of dependent floating-
# point operations (latency bound, ~150 cycles a substep), so ``advance`` steps a block of ships
# through each substep together and the CPU overlaps their independent chains. Block-sized
# scratch arrays stay in L1.
BLOCK = 64


@numba.njit(cache=True, inline="always")
def _phi0_start(
    kind: int, params: np.ndarray, t0: float, half_step: float
) -> tuple[float, float, float, float]:
    """Sine, cosine and half-substep rotation of the paper sinusoid's argument at ``t0``.

    The paper schedule ``level (sin(omega t - phase) + offset)`` is evaluated on the substep grid
    ``t0 + j h/2`` by rotating ``(sin, cos)`` with the angle-addition formulas: 4 trigonometric
    calls a control step instead of 3 a substep, with a rounding drift of a few ulp over a step
    (far below the integrator's 1e-6). Other kinds return zeros and use :func:`phi0_at` directly.
    """
    if kind != PAPER:
        return 0.0, 0.0, 0.0, 0.0
    arg = params[1] * t0 - params[2]
    rot = params[1] * half_step
    return math.sin(arg), math.cos(arg), math.sin(rot), math.cos(rot)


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
    """Advance a batch of ships (row ``i`` of every array) by ``dt`` in place.

    Classic RK4 over ``substeps`` internal steps for ``[yaw, yaw_rate, wave_pos, wave_vel]``; the
    rudder follows its exact piecewise solution :func:`rudder_at` with the command held. A crash
    (``|yaw_rate| > crash_rate`` or a non-finite value) is detected after each substep: the ship
    is then left at its last finite substep and ``crash_time[i]`` is that substep's start time
    (NaN for ships that did not crash). Every ship runs the same operations in the same order
    whatever the batch size, so a ship's trajectory does not depend on its neighbours.
    """
    n = state.shape[0]
    h = dt / substeps
    half = 0.5 * h
    h6 = h / 6.0
    size = min(BLOCK, n)
    # Per-ship scratch, one row per quantity: the state being integrated and the ship's constants
    # copied out of the strided parameter arrays so the inner loop reads contiguous memory.
    work = np.empty((25, size))
    x1, x2, w1, w2 = work[0], work[1], work[2], work[3]
    mu0, target, mu_a, phi_a = work[4], work[5], work[6], work[7]
    sin_, cos_, rot_s, rot_c = work[8], work[9], work[10], work[11]
    lvl, off, g0, p1, p2 = work[12], work[13], work[14], work[15], work[16]
    ww, wd, d, u, limit = work[17], work[18], work[19], work[20], work[21]
    rmax, stc, rlim = work[22], work[23], work[24]
    kinds = np.empty(size, dtype=np.int64)
    alive = np.empty(size, dtype=np.bool_)
    for start in range(0, n, BLOCK):
        m = min(BLOCK, n - start)
        for b in range(m):
            i = start + b
            s = state[i]
            x1[b], x2[b], w1[b], w2[b] = s[YAW], s[YAW_RATE], s[WAVE_POS], s[WAVE_VEL]
            mu0[b] = s[RUDDER]
            target[b] = rudder_target(
                action[i], s[RUDDER], rudder_max[i], rate_mode, rate_scale[i], rate_limit[i]
            )
            mu_a[b] = rudder_at(
                0.0, mu0[b], target[b], rudder_max[i], servo_tau[i], rate_limit[i], rate_mode
            )
            sin_[b], cos_[b], rot_s[b], rot_c[b] = _phi0_start(
                phi0_kind[i], phi0_par[i], t0[i], half
            )
            g0[b] = plant_gain[i, 0]
            lvl[b], off[b] = phi0_par[i, 0], phi0_par[i, 3]
            if phi0_kind[i] == PAPER:
                phi_a[b] = g0[b] * (lvl[b] * (sin_[b] + off[b]))
            else:
                phi_a[b] = g0[b] * phi0_at(phi0_kind[i], phi0_par[i], t0[i])[0]
            p1[b] = plant_gain[i, 1] * phi1[i]
            p2[b] = plant_gain[i, 2] * phi2[i]
            ww[b] = wave_omega[i] * wave_omega[i]
            wd[b] = 2.0 * wave_damping[i] * wave_omega[i]
            d[b], u[b], limit[b] = wind[i], wave_input[i], crash_rate[i]
            rmax[b], stc[b], rlim[b] = rudder_max[i], servo_tau[i], rate_limit[i]
            kinds[b] = phi0_kind[i]
            alive[b] = True
        for k in range(substeps):
            tau = k * h
            tau_mid = tau + half
            tau_end = (k + 1) * h
            for b in range(m):
                if not alive[b]:
                    continue
                kind = kinds[b]
                if kind == PAPER:
                    rs, rc = rot_s[b], rot_c[b]
                    s_mid = sin_[b] * rc + cos_[b] * rs
                    c_mid = cos_[b] * rc - sin_[b] * rs
                    s_end = s_mid * rc + c_mid * rs
                    c_end = c_mid * rc - s_mid * rs
                    phi_b = g0[b] * (lvl[b] * (s_mid + off[b]))
                    phi_c = g0[b] * (lvl[b] * (s_end + off[b]))
                else:
                    i = start + b
                    phi_b = g0[b] * phi0_at(kind, phi0_par[i], t0[i] + tau_mid)[0]
                    phi_c = g0[b] * phi0_at(kind, phi0_par[i], t0[i] + tau_end)[0]
                    s_end = c_end = 0.0
                mu_b = rudder_at(tau_mid, mu0[b], target[b], rmax[b], stc[b], rlim[b], rate_mode)
                mu_c = rudder_at(tau_end, mu0[b], target[b], rmax[b], stc[b], rlim[b], rate_mode)
                q1, q2, om2, dmp, wnd, inp = p1[b], p2[b], ww[b], wd[b], d[b], u[b]
                ya, ra, pa, va = x1[b], x2[b], w1[b], w2[b]
                # Stage derivatives: yaw' = yaw_rate, eq. (3) for yaw_rate', the wave filter.
                a2 = yaw_acceleration(ra, mu_a[b], phi_a[b], q1, q2, wnd + va)
                a4 = inp - om2 * pa - dmp * va
                rb, pb, vb = ra + half * a2, pa + half * va, va + half * a4
                b2 = yaw_acceleration(rb, mu_b, phi_b, q1, q2, wnd + vb)
                b4 = inp - om2 * pb - dmp * vb
                rc_, pc, vc = ra + half * b2, pa + half * vb, va + half * b4
                c2 = yaw_acceleration(rc_, mu_b, phi_b, q1, q2, wnd + vc)
                c4 = inp - om2 * pc - dmp * vc
                rd, pd, vd = ra + h * c2, pa + h * vc, va + h * c4
                d2 = yaw_acceleration(rd, mu_c, phi_c, q1, q2, wnd + vd)
                d4 = inp - om2 * pd - dmp * vd
                n1 = ya + h6 * (ra + 2.0 * rb + 2.0 * rc_ + rd)
                n2 = ra + h6 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
                if not (math.isfinite(n1) and math.isfinite(n2)) or abs(n2) > limit[b]:
                    i = start + b
                    s = state[i]
                    s[YAW], s[YAW_RATE], s[WAVE_POS], s[WAVE_VEL] = ya, ra, pa, va
                    s[RUDDER] = mu_a[b]
                    crash_time[i] = t0[i] + tau
                    alive[b] = False
                    continue
                x1[b], x2[b] = n1, n2
                w1[b] = pa + h6 * (va + 2.0 * vb + 2.0 * vc + vd)
                w2[b] = va + h6 * (a4 + 2.0 * b4 + 2.0 * c4 + d4)
                phi_a[b], mu_a[b] = phi_c, mu_c
                sin_[b], cos_[b] = s_end, c_end
        for b in range(m):
            if alive[b]:
                i = start + b
                s = state[i]
                s[YAW], s[YAW_RATE], s[WAVE_POS], s[WAVE_VEL] = x1[b], x2[b], w1[b], w2[b]
                s[RUDDER] = rudder_at(
                    dt, mu0[b], target[b], rudder_max[i], servo_tau[i], rate_limit[i], rate_mode
                )
                crash_time[i] = math.nan
