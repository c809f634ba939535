"""A policy's metadata (``STEM.json``): read within limits, checked against itself and the env.

Every check here works on keys the format requires (``action_map``, ``config``, the shapes,
``scenario``); none is skipped because an optional key is missing, so an edited map is caught
whatever else was removed. A mismatch is a ``ValueError`` naming the file and both values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ship_course_env.scenarios import RANDOM_SUFFIX

from .action_map import ActionMap
from .observation_history import check_depth
from .pickle_scan import UnsafePolicyError
from .untrusted import MAX_METADATA_BYTES, read_json_file
from .zoo_config import config_wrapper_kwargs


@dataclass(frozen=True)
class ObsNormalization:
    """Observation statistics of VecNormalize, as numbers: ``clip((x - mean) / sqrt(var + eps))``."""

    mean: np.ndarray
    var: np.ndarray
    clip_obs: float = 10.0
    epsilon: float = 1e-8


def read_metadata(meta_path: Path) -> dict[str, Any]:
    """The policy's metadata JSON (a mapping of at most :data:`MAX_METADATA_BYTES`, a regular
    file, bounded nesting); ``ValueError`` naming the file otherwise."""
    meta = read_json_file(meta_path, MAX_METADATA_BYTES, "policy metadata")
    if not isinstance(meta, dict):
        raise ValueError(f"policy metadata {meta_path} is corrupt: not a JSON object")
    return meta


def check_normalization(value: Any, obs_shape: tuple[int, ...], where: str) -> dict | None:
    """Validated observation statistics ``{mean, var, clip_obs, epsilon}`` or None."""
    if value is None:
        return None
    if isinstance(value, str):
        raise UnsafePolicyError(
            f"{where}: normalization refers to the pickle file {value!r}; pickle files are not "
            "loaded (they can run code): convert the policy with "
            "'python -m shipcourse.training.convert_policies' on a machine where it is trusted"
        )
    if not isinstance(value, dict):
        raise ValueError(f"{where}: normalization={value!r} must be null or a mapping")
    try:
        mean = np.asarray(value["mean"], dtype=np.float64)
        var = np.asarray(value["var"], dtype=np.float64)
        clip = float(value.get("clip_obs", 10.0))
        eps = float(value.get("epsilon", 1e-8))
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{where}: normalization statistics are incomplete: {exc!r}") from None
    for label, arr in (("mean", mean), ("var", var)):
        if arr.shape != obs_shape:
            raise ValueError(
                f"{where}: normalization {label} has shape {arr.shape}, the policy's "
                f"observation shape is {obs_shape}"
            )
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{where}: normalization {label} holds NaN or inf")
    if np.any(var < 0):
        raise ValueError(f"{where}: normalization var holds negative values")
    if not (math.isfinite(clip) and clip > 0 and math.isfinite(eps) and eps > 0):
        raise ValueError(f"{where}: clip_obs={clip!r} and epsilon={eps!r} must be finite and > 0")
    return {"mean": mean, "var": var, "clip_obs": clip, "epsilon": eps}


def check_action_map(meta: dict[str, Any], action_map: ActionMap, meta_path: Path) -> None:
    """The metadata's action map must be the one its recorded training config trained with.

    ``config`` is required (``save_policy`` always writes it); a config without an
    ``env_wrapper`` entry trained on the default map, so that is what ``action_map`` must be.
    """
    config = meta.get("config")
    if not isinstance(config, dict):
        raise ValueError(
            f"policy metadata {meta_path}: no 'config' mapping (the training config the action "
            "map is checked against); the file is incomplete or edited"
        )
    try:
        trained = ActionMap(**config_wrapper_kwargs(config))
    except (TypeError, ValueError) as exc:
        raise ValueError(f"policy metadata {meta_path}: bad env_wrapper in config: {exc}") from None
    if trained != action_map:
        raise ValueError(
            f"policy metadata {meta_path}: action_map {action_map} differs from the map of its "
            f"training config {trained} (edited?); the policy only works with the map it was "
            "trained with"
        )


def _shape(value: Any, what: str, where: Path) -> tuple[int, ...]:
    if not (
        isinstance(value, (list, tuple))
        and 0 < len(value) <= 4
        and all(isinstance(n, int) and not isinstance(n, bool) and 0 < n < 10_000 for n in value)
    ):
        raise ValueError(f"{where}: {what}={value!r} must be a list of positive integers")
    return tuple(value)


def recorded_shapes(
    meta: dict[str, Any], data: dict[str, Any], meta_path: Path, zip_path: Path
) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """Observation and action shapes from the metadata, checked against the archive's."""
    out = []
    for key, space in (
        ("observation_shape", "observation_space"),
        ("action_shape", "action_space"),
    ):
        readable = data.get(space, {})
        archived = readable.get("_shape") if isinstance(readable, dict) else None
        archived = _shape(archived, f"{space} shape", zip_path) if archived is not None else None
        if key in meta:
            shape = _shape(meta[key], key, meta_path)
            if archived is not None and archived != shape:
                raise ValueError(
                    f"policy {zip_path}: {key} {shape} in {meta_path} but {archived} in the archive"
                )
        elif archived is not None:
            shape = archived
        else:
            raise ValueError(f"policy {zip_path}: no {key} in {meta_path} nor in the archive")
        out.append(shape)
    return out[0], out[1]


def check_against_env(
    meta: dict[str, Any],
    obs_shape: tuple[int, ...],
    act_shape: tuple[int, ...],
    env: Any,
    meta_path: Path,
    allow_off_scenario: bool,
) -> dict[str, Any]:
    """Compare the policy's metadata with ``env``; returns the metadata (with ``off_scenario``
    recorded when ``allow_off_scenario`` lets a different scenario family through)."""
    obs_space = getattr(env, "single_observation_space", env.observation_space)
    act_space = getattr(env, "single_action_space", env.action_space)
    try:
        depth = check_depth(meta.get("observation_history", 1))
    except ValueError as exc:
        raise ValueError(f"policy {meta_path}: {exc}") from None
    env_obs = tuple(obs_space.shape)
    # A policy with an observation history reads depth x the env's entries.
    wanted = (depth * env_obs[0], *env_obs[1:]) if env_obs else env_obs
    for what, mine, theirs in (
        ("observation shape", obs_shape, wanted),
        ("action shape", act_shape, tuple(act_space.shape)),
    ):
        if mine != theirs:
            raise ValueError(f"policy {meta_path}: {what} {mine} does not match the env's {theirs}")
    scenario = env.unwrapped.scenario
    task = meta.get("task_kwargs") if isinstance(meta.get("task_kwargs"), dict) else {}
    mode = meta.get("env_action_mode", task.get("action_mode", "angle"))
    if scenario.action_mode != mode:
        raise ValueError(
            f"policy {meta_path}: trained on the env's action_mode={mode!r}, the env has "
            f"action_mode={scenario.action_mode!r}"
        )
    family = scenario.name.removesuffix(RANDOM_SUFFIX)
    trained = meta.get("scenario")
    if trained != family:
        if not allow_off_scenario:
            raise ValueError(
                f"policy {meta_path} was trained for scenario {trained!r}, the env runs "
                f"{family!r}; pass allow_off_scenario=true to run it there on purpose"
            )
        meta = dict(meta, off_scenario={"policy": trained, "env": family})
    return meta
