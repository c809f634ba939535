"""MPC course autopilot: rudder angle and rate limits, the steering gear, the reference's preview.

A linear time-varying model predictive controller (Fossen, *Handbook of Marine Craft
Hydrodynamics and Motion Control*, 2nd ed., 2021, Ch. 13 for the course-keeping models; Maciejowski,
*Predictive Control with Constraints*, 2002, for the condensed QP). Every control step:

1. **State.** The Kalman filter of :mod:`agents.lqg` (its low-frequency heading and rate, the
   bias; the wave motion is filtered out, as for ``lqg``).
2. **Preview.** The reference ``psi_d(t + s)`` and the nominal rudder gain ``phi0(t + s)`` over the
   horizon, from the episode's announced reference path and speed schedule
   (:func:`voyage_plan`: the ships' references are planned ahead; the paper's ``phi0`` schedule is
   known). Nothing else of the episode is read: not the plant's model error, the disturbances or
   the noise.
3. **Prediction.** The decision variables are the rudder angles ``delta_j`` at knots ``t + s_j``
   (the first one step ahead, then spaced out geometrically to the horizon), the rudder linear in
   between (held over each knot interval where the env holds the command: no servo, no rate
   limit). On the control grid the ship is the Nomoto model with the drift linearized along the
   reference, ``psi' = r``, ``r' = a r + phi0(t) delta + c(t) + b``, ``a = phi1``,
   ``c = N(psi_d') - phi1 psi_d'`` (first-order hold of the rudder, exact for a linear ramp), so the
   heading is affine in the knots: ``psi = f + S delta``.
4. **QP.** ``min sum_k (psi_k - psi_d,k)^2 / h^2 + move_weight sum_j ((delta_j - delta_{j-1}) /
   mu_max)^2`` subject to ``|delta_j| <= mu_max``, ``|delta_j - delta_{j-1}| <= r (s_j - s_{j-1})``
   (the rate limit) and ``|delta_j - e_j delta_{j-1}| <= (1 - e_j) mu_max``, ``e_j = exp(-(s_j -
   s_{j-1}) / T_s)`` (the servo cannot approach the angle limit faster than its exponential: the
   same steering-gear model as :mod:`shipcourse.benchmark.bounds`). Solved by OSQP (condensed,
   dense Hessian, warm started from the previous solution shifted; the Hessian is factorized once
   per ship while ``phi0`` is constant).
5. **Steering gear.** The command is the one that brings the rudder to ``delta_1`` at the end of
   the step through the servo and the rate limit (:func:`command_for`, the inverse of the env's
   exact actuator solution ``rudder_at``). Where OSQP fails, the ``lqg`` command is applied.

Why OSQP on a linearization rather than CasADi/IPOPT on the nonlinear model: the model is
linear up to the frigate's small cubic term (linearized along the reference, whose rate is known
ahead), so the QP is the exact problem to first order, and a warm-started OSQP solve of ~20
variables takes tens of microseconds where an IPOPT solve of the same horizon takes tens of
milliseconds (docs/controllers.md has the measured numbers).
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import sys
from collections.abc import Iterator, Mapping
from typing import Any

import gymnasium as gym
import numba
import numpy as np

from ship_course_env.dynamics import rudder_at
from ship_course_env.paths import reference_at
from ship_course_env.schedules import CONSTANT, phi0_at

from .base import check_number, info_matrix
from .laws import T_PHI1, T_PHI2, T_RUDDER, T_RUDDER_MAX, drift
from .lqg import LQGAgent

#: Knots of the rudder trajectory over the horizon.
KNOTS = 20
#: Default horizon in ship time constants ``1/|phi1|``.
HORIZON = 1.5


@contextlib.contextmanager
def quiet_stdout() -> Iterator[None]:
    """Silence standard output: Python's (CasADi prints through it) and the file descriptor
    (C libraries)."""
    sys.stdout.flush()
    saved, null = os.dup(1), os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(null)


def voyage_plan(env: gym.Env | gym.vector.VectorEnv) -> list[tuple[Any, ...]]:
    """Per ship, ``(path kind, path params, phi0 kind, phi0 params)`` of the current episode.

    The announced part of the episode: the reference path (a course-change plan, the paper's
    sinusoid) and the nominal ``phi0`` schedule (the speed plan). The plant's model error, the
    disturbances and the noise are not in it.
    """
    base = env.unwrapped
    episodes = base.episode_scenarios if hasattr(base, "episode_scenarios") else None
    if episodes is None:
        episodes = [base.episode_scenario]
    out = []
    for episode in episodes:
        path = episode.path()
        schedule = episode.plant()[0]
        out.append((path.kind, path.params(), schedule.kind, schedule.params()))
    return out


def knot_steps(horizon_steps: int, n_knots: int = KNOTS) -> np.ndarray:
    """Fine-step indices of the knots: 1, then geometric up to ``horizon_steps`` (unique)."""
    if horizon_steps <= n_knots:
        return np.arange(1, horizon_steps + 1)
    raw = np.geomspace(1.0, horizon_steps, n_knots)
    steps = np.unique(np.round(raw).astype(np.int64))
    return steps


#: Rudder angles (rad) this close to the reachable extreme count as at it (:func:`command_for`).
TIE = 1e-12


@numba.njit(cache=True)
def command_for(
    target: float, mu0: float, dt: float, rudder_max: float, servo: float, rate: float
) -> float:
    """The command ``u`` in ``[-rudder_max, rudder_max]`` whose rudder reaches ``target`` at the
    end of the step (``rudder_at(dt, mu0, u) = target``; the nearest reachable rudder when it
    cannot): bisection on the env's exact actuator solution, which is monotone in ``u``."""
    if servo <= 0.0 and not math.isfinite(rate):
        return min(max(target, -rudder_max), rudder_max)
    lo, hi = -rudder_max, rudder_max
    r_lo = rudder_at(dt, mu0, lo, rudder_max, servo, rate, False)
    r_hi = rudder_at(dt, mu0, hi, rudder_max, servo, rate, False)
    # A target at (or past) the reachable extreme, as where the QP's rate or servo constraint is
    # active, is reached by every command beyond an edge, all with the same rudder path: take the
    # edge, the least command. (Taking the full-scale command there made the command jump between
    # the two on the last bit of the target.)
    if target <= r_lo + TIE or target >= r_hi - TIE:
        low_side = target <= r_lo + TIE
        extreme = r_lo if low_side else r_hi
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            at = rudder_at(dt, mu0, mid, rudder_max, servo, rate, False)
            if (at <= extreme) if low_side else (at < extreme):
                lo = mid
            else:
                hi = mid
        return lo if low_side else hi
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if rudder_at(dt, mu0, mid, rudder_max, servo, rate, False) < target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@numba.njit(cache=True)
def _ship_matrices(a: float, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``psi' = r``, ``r' = a r + u`` over one step ``h``: the transition matrix and the input
    vectors of the input's start and end values (first-order hold: ``u`` linear over the step);
    closed forms, Taylor series near ``a = 0``."""
    ah = a * h
    if abs(ah) < 1e-5:
        e = 1.0 + ah
        z_rate, z_yaw = h * (1.0 + 0.5 * ah), h * h * (0.5 + ah / 6.0)
        f_rate, f_yaw = h * (0.5 + ah / 6.0), h * h * (1.0 / 6.0 + ah / 24.0)
    else:
        e = math.exp(ah)
        z_rate = (e - 1.0) / a  # int_0^h e^{a tau} d tau
        z_yaw = (z_rate - h) / a  # int_0^h (e^{a tau} - 1) / a d tau
        m_rate = (h * e - z_rate) / a  # int_0^h tau e^{a tau} d tau
        m_yaw = (m_rate - 0.5 * h * h) / a  # int_0^h tau (e^{a tau} - 1) / a d tau
        f_rate, f_yaw = z_rate - m_rate / h, z_yaw - m_yaw / h
    A = np.array([[1.0, z_rate], [0.0, e]])
    end = np.array([f_yaw, f_rate])
    return A, np.array([z_yaw, z_rate]) - end, end


@numba.njit(cache=True)
def predict(
    x0: np.ndarray, mu0: float, t: float, dt: float, n_steps: int, knots: np.ndarray,
    held: bool, a: float, phi1: float, phi2: float, bias: float, ref_kind: int,
    ref_par: np.ndarray, phi_kind: int, phi_par: np.ndarray, free: np.ndarray, S: np.ndarray,
    ref: np.ndarray,
) -> None:  # fmt: skip
    """Fill ``free`` (M,), ``S`` (M, N) and ``ref`` (M,): heading ``free + S delta`` and reference
    at the M fine steps of the horizon, for the knot rudders ``delta`` (module docstring)."""
    A, B0, B1 = _ship_matrices(a, dt)
    n_knots = knots.shape[0]
    yaw, rate = x0[0], x0[1]
    # Sensitivities of (yaw, rate) to [mu0, delta_1..N], updated in place.
    sy = np.zeros(n_knots + 1)
    sr = np.zeros(n_knots + 1)
    j = 0  # current knot interval: fine steps (knots[j-1], knots[j]]
    for k in range(n_steps):
        tk = t + k * dt
        while j < n_knots and knots[j] <= k:
            j += 1
        left = 0 if j == 0 else knots[j - 1]
        right = knots[j]
        phi_mid = phi0_at(phi_kind, phi_par, tk + 0.5 * dt)[0]
        yd = reference_at(ref_kind, ref_par, tk + 0.5 * dt)[1]
        c = drift(yd, 0.0, phi1, phi2) - a * yd + bias
        yaw, rate = (
            A[0, 0] * yaw + A[0, 1] * rate + (B0[0] + B1[0]) * c,
            A[1, 1] * rate + (B0[1] + B1[1]) * c,
        )
        # Only the columns of knots reached so far are nonzero.
        for m in range(min(j + 2, n_knots + 1)):
            sy[m] = A[0, 0] * sy[m] + A[0, 1] * sr[m]
            sr[m] = A[1, 1] * sr[m]
        # Weights of the step's start and end rudder on the interval's two knots (columns j and
        # j + 1: column 0 is mu0, column m the m-th knot); held: all on the end knot.
        w0 = 1.0 if held else (k - left) / (right - left)
        w1 = 1.0 if held else (k + 1 - left) / (right - left)
        sy[j] += phi_mid * (B0[0] * (1.0 - w0) + B1[0] * (1.0 - w1))
        sr[j] += phi_mid * (B0[1] * (1.0 - w0) + B1[1] * (1.0 - w1))
        sy[j + 1] += phi_mid * (B0[0] * w0 + B1[0] * w1)
        sr[j + 1] += phi_mid * (B0[1] * w0 + B1[1] * w1)
        free[k] = yaw + sy[0] * mu0
        for m in range(n_knots):
            S[k, m] = sy[m + 1]
        ref[k] = reference_at(ref_kind, ref_par, tk + dt)[0]


#: ``qp_terms`` computes ``S'S`` with loops up to this many multiply-adds (``M N^2``), with BLAS
#: beyond (measured: the paper's 15 x 15 S 59 us a step with loops, 103 us with BLAS; the
#: Mariner's 1609 x 20 S 1537 us with loops, 898 us with BLAS).
LOOP_WORK = 20_000


@numba.njit(cache=True)
def qp_terms(
    S: np.ndarray, free: np.ndarray, ref: np.ndarray, mu0: float, w: float, DtD: np.ndarray,
    D0: np.ndarray, scale: float, hessian: bool, H: np.ndarray, q: np.ndarray,
) -> None:  # fmt: skip
    """Fill ``q = 2 (S'r - w mu0 D_0)`` and, with ``hessian``, ``H = 2 (S'S + w D'D)``, with ``S``
    and the free response's error ``r = free - ref`` in units of ``scale`` (step 4 of the module
    docstring; ``DtD = D'D`` and ``D0 = D[0]`` are the ship's constants)."""
    M, N = S.shape
    if M * N * N > LOOP_WORK:  # long horizons: BLAS
        Ss = S / scale
        if hessian:
            H[:, :] = 2.0 * (np.dot(Ss.T, Ss) + w * DtD)
        q[:] = 2.0 * (np.dot(Ss.T, (free - ref) / scale) - w * mu0 * D0)
        return
    # Short horizons (the paper case: 15 steps): plain loops beat BLAS's call overhead.
    if hessian:
        H[:, :] = 0.0
    q[:] = 0.0
    row = np.empty(N)
    for k in range(M):  # one pass over the rows of S (C order), the upper triangle of H
        for a in range(N):
            row[a] = S[k, a] / scale
        r = (free[k] - ref[k]) / scale
        for a in range(N):
            sa = row[a]
            q[a] += sa * r
            if hessian:
                for b in range(a, N):
                    H[a, b] += sa * row[b]
    for a in range(N):
        q[a] = 2.0 * (q[a] - w * mu0 * D0[a])
        if not hessian:
            continue
        for b in range(a, N):
            H[a, b] = 2.0 * (H[a, b] + w * DtD[a, b])
            H[b, a] = H[a, b]


@numba.njit(cache=True)
def cholesky_lower(H: np.ndarray, L: np.ndarray) -> bool:
    """``L L' = H`` in place (lower triangle of ``L``); False where ``H`` is not positive definite."""
    n = H.shape[0]
    L[:, :] = 0.0
    for j in range(n):
        d = H[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if not d > 0.0:
            return False
        L[j, j] = math.sqrt(d)
        for i in range(j + 1, n):
            acc = H[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            L[i, j] = acc / L[j, j]
    return True


@numba.njit(cache=True)
def unconstrained_optimum(
    L: np.ndarray, q: np.ndarray, C: np.ndarray, lo: np.ndarray, hi: np.ndarray, x: np.ndarray
) -> bool:
    """``x = -H^-1 q`` from the Cholesky factor ``L`` of ``H``; True when ``lo <= C x <= hi`` (then
    ``x`` solves the QP: most course-keeping steps need no QP solver)."""
    n = q.shape[0]
    y = np.empty(n)
    for i in range(n):  # L y = -q
        acc = -q[i]
        for k in range(i):
            acc -= L[i, k] * y[k]
        y[i] = acc / L[i, i]
    for i in range(n - 1, -1, -1):  # L' x = y
        acc = y[i]
        for k in range(i + 1, n):
            acc -= L[k, i] * x[k]
        x[i] = acc / L[i, i]
    for j in range(C.shape[0]):
        g = 0.0
        for k in range(n):
            g += C[j, k] * x[k]
        if not (lo[j] <= g <= hi[j]):
            return False
    return True


#: OSQP settings: tight tolerances (heading errors of 1e-5 rad matter).
OSQP_SETTINGS = {
    "eps_abs": 1e-6,
    "eps_rel": 1e-6,
    "max_iter": 4000,
    "polishing": False,  # (osqp 1.1 prints a line per solve when polishing finds no active set)
    "warm_starting": True,
    "verbose": False,
}
#: QP solvers: CasADi's qpOASES (default) or OSQP.
QP_SOLVERS = ("qpoases", "osqp")
#: Heading errors are measured in this unit (rad) inside the QP (an objective of order one).
ERROR_SCALE = 1e-3


class MPCAgent(LQGAgent):
    """Linear time-varying MPC with the steering gear and the reference's preview (module doc).

    Parameters: ``horizon`` (s; default 1.5 ship time constants ``1/|phi1|``), ``knots`` (the
    rudder knots over it, 20), ``move_weight`` (the weight of rudder moves against heading
    errors in ``ERROR_SCALE`` units, 1e-6), and the filter's ``accel_noise`` (:mod:`agents.lqg`).
    """

    name = "mpc"
    #: A QP a step: the map's hundreds of cells would take hours (the main sweep runs).
    robustness_map = False

    def __init__(
        self,
        env: gym.Env | gym.vector.VectorEnv,
        horizon: float | None = None,
        knots: int = KNOTS,
        move_weight: float = 1e-6,
        accel_noise: float = 1e-3,
        qp_solver: str = "qpoases",
    ) -> None:
        super().__init__(env, accel_noise=accel_noise)
        self._env = env.unwrapped
        scenario = self._env.scenario
        self.horizon = None if horizon is None else check_number("horizon", horizon, 0.0, 1e5)
        if isinstance(knots, bool) or not isinstance(knots, int) or not 1 <= knots <= 200:
            raise ValueError(f"knots={knots!r}: must be an integer in [1, 200]")
        self.n_knots = knots
        self.move_weight = check_number("move_weight", move_weight, 0.0, 1e6, low_open=False)
        if qp_solver not in QP_SOLVERS:
            raise ValueError(f"qp_solver={qp_solver!r}: allowed {', '.join(QP_SOLVERS)}")
        self.qp_solver = qp_solver
        self.rate = float(scenario.rudder_rate_max)
        self.held = self.servo <= 0.0 and math.isinf(self.rate)
        self._solvers: list[Any] = []
        self._plans: list[tuple[Any, ...]] = []
        self.failures = np.zeros(self.num_envs)

    def reset(self) -> None:
        super().reset()
        self._solvers = []
        if hasattr(self, "failures"):
            self.failures[:] = 0.0

    @property
    def stats(self) -> dict[str, Any]:
        """``qp_failures``: steps where OSQP did not solve and the ``lqg`` command was applied."""
        f = getattr(self, "failures", np.zeros(1))
        return {"qp_failures": f.copy() if self.batched else float(f[0])}

    @stats.setter
    def stats(self, value: dict[str, Any]) -> None:
        pass

    def act(self, observation: np.ndarray, info: Mapping[str, Any]) -> np.ndarray:
        rows = info_matrix(info, self.num_envs)
        # The filter, and the lqg command kept as the fallback.
        if self.filter_and_command(rows):
            self._plans = voyage_plan(self._env)
            self._solvers = [self._new_problem(rows[i]) for i in range(self.num_envs)]
        ts = np.asarray(info["t"], dtype=float).reshape(-1)
        for i in range(self.num_envs):
            self._out[i] = self._solve(i, rows[i], float(ts[i]), self._out[i])
        return self._shape(self._out.astype(np.float32))

    def _new_problem(self, row: np.ndarray) -> dict[str, Any]:
        # The ship's knots, constraint matrix and bounds (OSQP is set up on the first solve).
        phi1 = row[T_PHI1]
        horizon = self.horizon or HORIZON / max(abs(phi1), 1e-6)
        knots = knot_steps(max(1, round(horizon / self.dt)), self.n_knots)
        n = knots.shape[0]
        spans = np.diff(np.concatenate([[0], knots])) * self.dt
        D = np.eye(n) - np.eye(n, k=-1)  # delta_j - delta_{j-1} (delta_0 = mu0: in the bounds)
        blocks, shift, width = [np.eye(n)], [np.zeros(n)], [np.full(n, row[T_RUDDER_MAX])]
        if math.isfinite(self.rate):
            blocks.append(D)
            shift.append(np.eye(n)[0])
            width.append(self.rate * spans)
        if self.servo > 0.0:
            e = np.exp(-spans / self.servo)
            blocks.append(np.eye(n) - np.diag(e[1:], k=-1))
            shift.append(e[0] * np.eye(n)[0])
            width.append((1.0 - e) * row[T_RUDDER_MAX])
        triu = np.triu_indices(n)
        order = np.lexsort((triu[0], triu[1]))  # column-major: the order of csc data
        return {
            "knots": knots,
            "C": np.vstack(blocks),
            "shift": np.concatenate(shift),
            "width": np.concatenate(width),
            "D": D,
            "triu": (triu[0][order], triu[1][order]),
            "free": np.zeros(knots[-1]),
            "S": np.zeros((knots[-1], n)),
            "ref": np.zeros(knots[-1]),
            "osqp": None,
            "fixed": False,
            "DtD": D.T @ D,
            "H": np.zeros((n, n)),
            "q": np.zeros(n),
            "L": np.zeros((n, n)),
            "x": np.zeros(n),
            "factored": False,
        }

    def qp(self, i: int, row: np.ndarray, t: float) -> tuple[np.ndarray, ...]:
        """Ship ``i``'s QP at time ``t``: ``(H, q, C, lo, hi)`` of ``min 1/2 x'Hx + q'x`` subject
        to ``lo <= C x <= hi`` over the knot rudders ``x`` (module docstring)."""
        p = self._solvers[i]
        ref_kind, ref_par, phi_kind, phi_par = self._plans[i]
        # A constant phi0: the same S (the drift's nonlinear part is in the free response only),
        # so the same Hessian at every step: built on the first and kept once it factors.
        p["fixed"] = phi_kind == CONSTANT
        mu0, limit = row[T_RUDDER], row[T_RUDDER_MAX]
        phi1, phi2 = row[T_PHI1], row[T_PHI2]
        x = self.xhat[i]
        predict(
            x[:2].copy(), mu0, t, self.dt, p["knots"][-1], p["knots"], self.held, phi1, phi1,
            phi2, x[2], ref_kind, ref_par, phi_kind, phi_par, p["free"], p["S"], p["ref"],
        )  # fmt: skip
        H, q = p["H"], p["q"]
        w = self.move_weight / limit**2
        hessian = not (p["fixed"] and p["factored"])
        qp_terms(
            p["S"], p["free"], p["ref"], mu0, w, p["DtD"], p["D"][0], ERROR_SCALE, hessian, H, q
        )
        return H, q, p["C"], -p["width"] + p["shift"] * mu0, p["width"] + p["shift"] * mu0

    def _solve(self, i: int, row: np.ndarray, t: float, fallback: float) -> float:
        """The action of ship ``i``: the first knot of the QP's solution through the steering
        gear's inverse, or ``fallback`` (the lqg action) where the QP solver fails."""
        p = self._solvers[i]
        mu0, limit = row[T_RUDDER], row[T_RUDDER_MAX]
        H, q, C, lo, hi = self.qp(i, row, t)
        # The unconstrained optimum, where it meets every limit, is the QP's solution: most
        # course-keeping steps need no QP solver. (H is positive definite: move_weight > 0 or
        # S of full column rank; where it is not, the QP solver decides.)
        if not (p["fixed"] and p["factored"]):
            p["factored"] = cholesky_lower(H, p["L"])
        x = p["x"]
        if p["factored"] and unconstrained_optimum(p["L"], q, C, lo, hi, x):
            return self._action(float(x[0]), mu0, limit)
        x = self._qpoases(p, H, q, C, lo, hi) if self.qp_solver == "qpoases" else None
        if self.qp_solver == "osqp":
            x = self._osqp(p, H, q, C, lo, hi)
        if x is None or not np.all(np.isfinite(x)):
            self.failures[i] += 1.0
            return fallback
        return self._action(float(x[0]), mu0, limit)

    def _qpoases(self, p: dict[str, Any], H, q, C, lo, hi) -> np.ndarray | None:
        # CasADi's qpOASES interface (active set: the exact solution of the small dense QP).
        import casadi as ca

        solver = p.get("qpoases")
        if solver is None:
            shape = {"h": ca.Sparsity.dense(*H.shape), "a": ca.Sparsity.dense(*C.shape)}
            opts = {"printLevel": "none", "print_time": False, "error_on_fail": False}
            with quiet_stdout():  # qpOASES prints its licence on a process's first solve
                solver = p["qpoases"] = ca.conic("mpc", "qpoases", shape, opts)
                sol = solver(h=H, g=q, a=C, lba=lo, uba=hi)
        else:
            sol = solver(h=H, g=q, a=C, lba=lo, uba=hi)
        if not solver.stats().get("success", False):
            return None
        return np.asarray(sol["x"]).ravel()

    def _osqp(self, p: dict[str, Any], H, q, C, lo, hi) -> np.ndarray | None:
        # OSQP (ADMM), warm started from the previous step's solution.
        import osqp
        import scipy.sparse as sp

        rows_, cols_ = p["triu"]
        solver = p["osqp"]
        if solver is None:
            solver = osqp.OSQP()
            P = sp.csc_matrix((H[rows_, cols_], (rows_, cols_)), shape=H.shape)
            solver.setup(P=P, q=q, A=sp.csc_matrix(C), l=lo, u=hi, **OSQP_SETTINGS)
            p["osqp"] = solver
        elif p["fixed"]:  # the Hessian stays factorized while phi0 and the knots do not change
            solver.update(q=q, l=lo, u=hi)
        else:
            solver.update(Px=H[rows_, cols_], q=q, l=lo, u=hi)
        res = solver.solve(raise_error=False)
        return res.x if res.info.status_val in (1, 2) else None

    def _action(self, target: float, mu0: float, limit: float) -> float:
        # The command that brings the rudder to ``target`` by the end of the step.
        if self._rate_mode:
            a = (target - mu0) / self._rate_per_action
        else:
            a = command_for(target, mu0, self.dt, limit, self.servo, self.rate) / limit
        return min(max(a, -1.0), 1.0)
