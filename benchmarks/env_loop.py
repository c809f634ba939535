"""The env side of PPO on the paper case: a DummyVecEnv loop, CPU time per env step.

    python benchmarks/env_loop.py             # 4 envs, 4,000 vector steps a run, 7 rounds

Runs, interleaved in rounds within one process (a shared machine's load changes by the
minute): ``make_vec_env("ShipCourse-v0")`` (4 envs, random actions: the paper plant crashes at
nearly every step, so a step is also an episode end and a reset), the same with the kernel
calls of the previous code (``--old-calls`` style, see below), and ``make_vec_env("Pendulum-v1")``.

The old call style is emulated, with the same compiled code and results: the step kernel called
with its 22 separate arrays (what ``ShipBatch.step`` did before the packed buffers), the reset
through a compiled wrapper taking as many arguments as the old reset kernel (21 arrays, 9
scalars) and forwarding to the packed one, and ``StepInfo.__deepcopy__`` visiting every key.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

import numba
import numpy as np

import ship_course_env  # noqa: F401  (registers the env)
from ship_course_env import batch as sb
from ship_course_env import env as se

_RESET = sb._reset_row_kernel
_NEW = (sb.ShipBatch.step, se.StepInfo.__deepcopy__, sb._reset_row_kernel)
_CURRENT: list[Any] = [None]  # the arrays of the batch being reset (for the old-style call)


# The old reset kernel took these arrays besides the ones the packed kernel takes (21 in all).
_OLD_EXTRA = (
    "state", "t", "steps", "n_steps", "delay_steps", "_delay_pos", "applied", "params",
    "iparams", "noise", "_noise_buffer", "_noise_next", "wind", "wave_input", "last_action",
    "crash_time",
)  # fmt: skip


@numba.njit(cache=True)
def _old_reset(
    i, yaw, rate, wave_pos, wave_vel, wind0, n0, first, delay, f, k, c, obs, line, *extra
):
    # The old reset kernel's argument count; the work is the packed kernel's.
    _RESET(i, yaw, rate, wave_pos, wave_vel, wind0, n0, first, delay, f, k, c, obs, line)


def _old_reset_kernel(*args: Any) -> None:
    _old_reset(*args, *_CURRENT[0])  # the batch's arrays, a tuple built once as before


def _old_step(self: sb.ShipBatch, action: np.ndarray, rngs: list, active: Any = None) -> None:
    if active is None:
        active = self._all_active
    if self._any_noise:
        self.refill(rngs, active)
    sb.step_kernel(action, active, *self.step_arguments())


def _old_deepcopy(self: se.StepInfo, memo: dict) -> se.StepInfo:
    out = se.StepInfo(self)
    for key in self:
        if key not in se._SCALAR_KEYS and type(self[key]) not in se._ATOMIC:
            out[key] = se._deep_copy(self[key], memo)
    return out


def _track_resets(venv: Any) -> None:
    # The old-style reset call finds the arrays of the batch being reset through _CURRENT.
    for env in venv.envs:
        batch = env.unwrapped.batch
        original = batch.reset_row

        extra = tuple(getattr(batch, name) for name in _OLD_EXTRA)

        def reset_row(i: int, scenario: Any, rng: Any, extra=extra, original=original) -> None:
            _CURRENT[0] = extra
            original(i, scenario, rng)

        batch.reset_row = reset_row


def _loop(venv: Any, actions: np.ndarray, old: bool) -> float:
    """CPU seconds of one reset and ``len(actions)`` vector steps."""
    if old:
        sb.ShipBatch.step, se.StepInfo.__deepcopy__ = _old_step, _old_deepcopy
        sb._reset_row_kernel = _old_reset_kernel
    try:
        start = time.process_time()
        venv.reset()
        for a in actions:
            venv.step(a)
        return time.process_time() - start
    finally:
        sb.ShipBatch.step, se.StepInfo.__deepcopy__, sb._reset_row_kernel = _NEW


def main() -> None:
    from stable_baselines3.common.env_util import make_vec_env

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=4000, help="vector steps per run")
    p.add_argument("--rounds", type=int, default=7)
    args = p.parse_args()
    n_envs = 4
    actions = np.random.default_rng(0).uniform(-1, 1, (args.steps, n_envs, 1)).astype(np.float32)
    ship = make_vec_env("ShipCourse-v0", n_envs=n_envs, seed=0)
    _track_resets(ship)
    pendulum = make_vec_env("Pendulum-v1", n_envs=n_envs, seed=0)
    cases: dict[str, Callable[[], float]] = {
        "ShipCourse, old calls": lambda: _loop(ship, actions, old=True),
        "ShipCourse": lambda: _loop(ship, actions, old=False),
        "Pendulum-v1": lambda: _loop(pendulum, actions, old=False),
    }
    for run in cases.values():  # warm-up (compilation)
        run()
    us = {name: [] for name in cases}
    for _ in range(args.rounds):
        for name, run in cases.items():
            us[name].append(run() / (args.steps * n_envs) * 1e6)
    for name, values in us.items():
        rounds = " ".join(f"{v:.1f}" for v in values)
        print(f"{name:22s} {np.median(values):6.1f} us CPU per env step (rounds {rounds})")
    old, new, pend = (np.array(v) for v in us.values())
    for label, ratio in (
        ("new / old", new / old),
        ("old / Pendulum", old / pend),
        ("new / Pendulum", new / pend),
    ):
        rounds = " ".join(f"{r:.2f}" for r in ratio)
        print(f"{label:15s} median {np.median(ratio):.2f} (rounds {rounds})")


if __name__ == "__main__":
    main()
