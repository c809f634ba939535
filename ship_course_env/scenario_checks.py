"""Validation of scenario parameters: the documented ranges, the checks of one value, of a set of
overrides and of a whole scenario. Every error is a ``ValueError`` naming the field and what is
allowed (``make`` overrides, reset options and config files all come through here).
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING, Any

import numpy as np

from .numbers import as_scalar, check_number, range_text
from .schedules import SlowDown
from .ships import SHIPS

if TYPE_CHECKING:  # the Scenario type only annotates; scenarios.py imports this module
    from .scenarios import Scenario

INF = math.inf
# field: (low, high, low_open, description); numbers are inclusive unless low_open.
RANGES: dict[str, tuple[float, float, bool]] = {
    "dt": (0.0, 10.0, True),
    "horizon": (0.0, 1e6, True),
    "substeps": (1, 100_000, False),
    "max_substep": (0.0, 10.0, True),
    "phi1": (-1e4, 1e4, False),
    "phi2": (-1e4, 1e4, False),
    "speed": (0.0, 100.0, False),
    "ref_amplitude_scale": (0.0, 100.0, False),
    "ref_frequency_scale": (1e-6, 100.0, False),  # far below: the scaled omega underflows
    "initial_yaw": (-100.0, 100.0, False),
    "initial_yaw_rate": (-10.0, 10.0, False),
    "start_time": (0.0, 1e6, False),
    "random_start_time": (0.0, 1e6, False),
    "rudder_max": (0.0, 1e4, True),
    "rudder_rate_max": (0.0, INF, True),
    "servo_time_constant": (0.0, 1e3, False),
    "rate_action_scale": (0.0, 1e8, True),
    "wave_std": (0.0, 1e3, False),
    "wave_omega": (0.0, 100.0, True),
    "wave_damping": (0.0, 10.0, True),
    "wind_std": (0.0, 1e3, False),
    "wind_time_constant": (0.0, 1e6, True),
    "yaw_noise_std": (0.0, 10.0, False),
    "yaw_rate_noise_std": (0.0, 10.0, False),
    "action_delay": (0.0, 1e3, False),
    "crash_yaw_rate": (0.0, 1e4, True),
    "reward_sigma": (0.0, 1e3, True),
    "rudder_penalty": (0.0, 0.5, False),
    "survival_bonus": (0.0, 1.0, False),
    "heading_scale": (0.0, 1e3, True),
}
ACTION_MODES = ("angle", "rate")
MAX_EPISODE_STEPS = 10_000_000
MODEL_ERROR_LIMIT = 0.9
#: Longest command delay in control steps (the delay line holds one float per step and ship).
MAX_DELAY_STEPS = 100_000


# Schedule and path parameters (``phi0_<field>``, ``ref_<field>``, each entry of a tuple field):
# bounds that keep phi0, y_d and their derivatives finite in float64 (with the scales above, the
# largest products such as ``level * omega`` or ``A w^3`` stay below about 1e16).
SCHEDULE_RANGES: dict[str, tuple[float, float, bool]] = {
    "level": (0.0, 1e6, True),
    "omega": (0.0, 100.0, False),
    "phase": (-1e3, 1e3, False),
    "offset": (-100.0, 100.0, False),
    "value": (-1e6, 1e6, False),
    "speed_ratio": (0.0, 1.0, True),
    "t_start": (0.0, 1e6, False),
    "duration": (0.0, 1e6, True),
}
REFERENCE_RANGES: dict[str, tuple[float, float, bool]] = {
    "amplitudes": (-100.0, 100.0, False),
    "omegas": (0.0, 100.0, False),
    "phases": (-1e3, 1e3, False),
    "bias": (-100.0, 100.0, False),
    "times": (0.0, 1e6, False),
    "headings": (-100.0, 100.0, False),
    "omega": (1e-6, 100.0, False),
    "initial": (-100.0, 100.0, False),
}


def _check_number(name: str, value: Any, bounds: tuple[float, float, bool] | None = None) -> float:
    low, high, low_open = RANGES[name] if bounds is None else bounds
    return check_number(name, value, low, high, low_open=low_open, integer=name == "substeps")


def _range_text(name: str, bounds: tuple[float, float, bool] | None = None) -> str:
    low, high, low_open = RANGES[name] if bounds is None else bounds
    return range_text(low, high, low_open)


def _check_field(key: str, field_name: str, value: Any, default: Any, table: dict) -> Any:
    """Validate a ``phi0_*`` or ``ref_*`` override: a number, or a sequence of numbers for a tuple
    field, each inside ``table[field_name]`` (any finite number if the field has no entry)."""
    bounds = table.get(field_name, (-math.inf, math.inf, False))
    if isinstance(default, tuple):
        try:
            flat = not isinstance(value, (str, bytes)) and np.ndim(value) == 1
        except ValueError:  # ragged nested lists
            flat = False
        if not (flat and isinstance(value, (tuple, list, np.ndarray))):
            raise ValueError(
                f"{key}={value!r}: must be a flat sequence of numbers, each in "
                f"{_range_text(key, bounds)}"
            )
        try:
            return tuple(_check_number(key, item, bounds) for item in value)
        except ValueError:
            raise ValueError(
                f"{key}={value!r}: every entry must be a number in {_range_text(key, bounds)}"
            ) from None
    v = _check_number(key, value, bounds)
    if math.isinf(v):
        raise ValueError(f"{key}={value!r}: must be a finite number")
    return v


def _model_error(value: Any) -> tuple[float, float, float]:
    allowed = (
        f"must be a number or three numbers (phi0, phi1, phi2), "
        f"each in [-{MODEL_ERROR_LIMIT}, {MODEL_ERROR_LIMIT}]"
    )
    numeric = (int, float, np.integer, np.floating)
    value = as_scalar(value)
    if isinstance(value, numeric) and not isinstance(value, bool):
        items: tuple[Any, ...] = (value,) * 3
    elif isinstance(value, (tuple, list, np.ndarray)) and np.ndim(value) == 1 and len(value) == 3:
        items = tuple(value)
    else:
        raise ValueError(f"model_error={value!r}: {allowed}")
    if any(isinstance(v, bool) or not isinstance(v, numeric) for v in items):
        raise ValueError(f"model_error={value!r}: {allowed}")
    try:
        values = tuple(float(v) for v in items)
    except OverflowError:  # an integer too large for a float: outside the range
        values = (math.inf,)
    for v in values:
        if not -MODEL_ERROR_LIMIT <= v <= MODEL_ERROR_LIMIT:  # also rejects NaN
            raise ValueError(
                f"model_error={value!r}: relative errors must lie in "
                f"[-{MODEL_ERROR_LIMIT}, {MODEL_ERROR_LIMIT}]"
            )
    return values  # type: ignore[return-value]


def override_names(scenario: Scenario) -> list[str]:
    """Every keyword ``make_scenario`` accepts for this scenario."""
    names = [*RANGES, "action_mode", "model_error", "model_error_random", "randomize"]
    names += ["start_on_reference"]
    names += [f"phi0_{f.name}" for f in dataclasses.fields(scenario.phi0_schedule)]
    names += [f"ref_{f.name}" for f in dataclasses.fields(scenario.reference)]
    return sorted(names)


def apply_overrides(scenario: Scenario, overrides: dict[str, Any]) -> Scenario:
    """Return ``scenario`` with validated overrides; unknown keys raise ``ValueError``."""
    changes: dict[str, Any] = {}
    schedule_changes: dict[str, Any] = {}
    reference_changes: dict[str, Any] = {}
    schedule_fields = {f.name for f in dataclasses.fields(scenario.phi0_schedule)}
    reference_fields = {f.name for f in dataclasses.fields(scenario.reference)}
    for key, value in overrides.items():
        if key in RANGES:
            changes[key] = _check_number(key, value)
        elif key == "action_mode":
            if value not in ACTION_MODES:
                raise ValueError(f"action_mode={value!r}: must be one of {ACTION_MODES}")
            changes[key] = value
        elif key == "model_error":
            changes[key] = _model_error(value)
        elif key in ("model_error_random", "randomize", "start_on_reference"):
            if not isinstance(value, (bool, np.bool_)):
                raise ValueError(f"{key}={value!r}: must be True or False")
            changes[key] = bool(value)
        elif key.startswith("phi0_") and key[5:] in schedule_fields:
            default = getattr(scenario.phi0_schedule, key[5:])
            schedule_changes[key[5:]] = _check_field(key, key[5:], value, default, SCHEDULE_RANGES)
        elif key.startswith("ref_") and key[4:] in reference_fields:
            default = getattr(scenario.reference, key[4:])
            reference_changes[key[4:]] = _check_field(
                key, key[4:], value, default, REFERENCE_RANGES
            )
        else:
            raise ValueError(
                f"unknown parameter {key!r} for scenario {scenario.name!r}; allowed: "
                + ", ".join(override_names(scenario))
            )
    if schedule_changes:
        changes["phi0_schedule"] = dataclasses.replace(scenario.phi0_schedule, **schedule_changes)
    if reference_changes:
        try:
            changes["reference"] = dataclasses.replace(scenario.reference, **reference_changes)
        except (TypeError, ValueError) as exc:
            given = ", ".join(f"ref_{k}={v!r}" for k, v in reference_changes.items())
            raise ValueError(f"reference override {given}: {exc}") from None
    _check_not_ignored(scenario, overrides)
    if ("dt" in changes or "max_substep" in changes) and "substeps" not in changes:
        # Keep the internal step (and so the accuracy) when only dt changes.
        dt = changes.get("dt", scenario.dt)
        max_substep = changes.get("max_substep", scenario.max_substep)
        ratio = dt / max_substep  # may be inf for a tiny max_substep: check before ceil
        most = RANGES["substeps"][1]
        if not ratio <= most:
            raise ValueError(
                f"max_substep={max_substep!r} with dt={dt!r} needs {ratio:.3g} RK4 substeps per "
                f"step; at most {most} allowed (raise max_substep or set substeps)"
            )
        changes["substeps"] = max(1, math.ceil(ratio - 1e-9))
    result = dataclasses.replace(scenario, **changes)
    _check_consistency(result)
    return result


def _check_not_ignored(scenario: Scenario, overrides: dict[str, Any]) -> None:
    # A ship model sets phi0, phi1 and phi2 from its speed (see Scenario.plant), so these
    # overrides would be silently ignored there; and speed means nothing without a ship model.
    if scenario.ship:
        for key in ("phi1", "phi2", "phi0_value"):
            if key in overrides:
                raise ValueError(
                    f"{key}: on scenario {scenario.name!r} the {SHIPS[scenario.ship].name} data "
                    "set phi0, phi1 and phi2 from the speed; override speed (or model_error) "
                    "instead"
                )
    elif "speed" in overrides:
        raise ValueError(
            f"speed: scenario {scenario.name!r} has no ship model (speed applies to "
            + ", ".join(f"the {ship.name}" for ship in SHIPS.values())
            + " scenarios); override phi0_*, phi1 and phi2 instead"
        )


def _check_consistency(s: Scenario) -> None:
    try:  # the scales multiply the path's parameters: a tiny frequency scale underflows omega
        s.path()
    except ValueError as exc:
        raise ValueError(
            f"ref_frequency_scale={s.ref_frequency_scale!r}, ref_amplitude_scale="
            f"{s.ref_amplitude_scale!r}: the scaled reference is invalid ({exc})"
        ) from None
    if s.rudder_penalty > s.survival_bonus:
        # Then a surviving step could earn less than the crash step's 0 and crashing would pay.
        raise ValueError(
            f"rudder_penalty={s.rudder_penalty} > survival_bonus={s.survival_bonus}: a surviving "
            "step could earn less than a crash (reward 0), so crashing would pay; need "
            "rudder_penalty <= survival_bonus"
        )
    if s.ship:
        s.plant()  # raises if the speed is outside the ship's data
    sched = s.phi0_schedule
    if isinstance(sched, SlowDown):
        if not 0.0 < sched.speed_ratio <= 1.0:
            raise ValueError(f"phi0_speed_ratio={sched.speed_ratio}: allowed range is (0, 1]")
        if sched.duration <= 0.0:
            raise ValueError(f"phi0_duration={sched.duration}: must be > 0")
    if s.action_mode == "rate" and not math.isfinite(s.rate_action_scale):
        raise ValueError("rate_action_scale must be finite in rate mode")
    steps = s.action_delay / s.dt
    if abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
        raise ValueError(
            f"action_delay={s.action_delay!r}: must be a whole number of control steps "
            f"(a multiple of dt={s.dt!r}: 0, {s.dt!r}, {2 * s.dt!r}, ...)"
        )
    if round(steps) > MAX_DELAY_STEPS:
        raise ValueError(
            f"action_delay={s.action_delay!r}: at most {MAX_DELAY_STEPS} control steps of "
            f"dt={s.dt!r} allowed"
        )
    # horizon / dt overflows to inf for a subnormal dt: compare before rounding it to an int.
    steps = s.horizon / s.dt
    if not steps <= MAX_EPISODE_STEPS:
        raise ValueError(
            f"dt={s.dt!r} with horizon={s.horizon!r}: {steps:.3g} steps per episode; at most "
            f"{MAX_EPISODE_STEPS:.0e} allowed (raise dt or shorten the horizon)"
        )
    if s.dt > s.horizon:
        raise ValueError(
            f"dt={s.dt!r} > horizon={s.horizon!r}: an episode must hold at least one whole "
            "step; allowed: dt <= horizon"
        )
