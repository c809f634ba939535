"""Policy files that load without running code: which files make a policy, and its network.

A policy is ``STEM.zip`` (a stable-baselines3 archive, as ``model.save`` writes it) and
``STEM.json`` (metadata: algorithm, scenario, shapes, action map, network and observation
normalization statistics). Loading never unpickles anything; the work is split by job:

* :mod:`agents.pickle_scan`: the static scan of the archive's pickles (exact allowlist);
* :mod:`agents.policy_archive`: the archive's ``data`` (JSON) and ``policy.pth`` (weights only),
  read within size limits, the weights checked finite float32;
* :mod:`agents.policy_metadata`: ``STEM.json`` read within limits and checked against itself
  and the env;
* :mod:`agents.zoo_config`: ``policy_kwargs`` and ``env_wrapper`` as plain data, with the
  network size limits;
* :mod:`agents.untrusted`: the byte, depth and node limits of every untrusted file.

This module holds the file layout (:func:`policy_files`, the refusal of ``.pkl`` neighbours) and
builds the torch policy. A ``.pkl`` file next to a policy (the old normalization format) is
refused with a message naming it: ``python -m shipcourse.training.convert_policies`` converts
such files once, on a machine where they are trusted.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

# The names the loaders and tools import from here (defined in the modules of each job).
from .pickle_scan import SAFE_GLOBALS, UnsafePolicyError, pickle_globals, unsafe_globals
from .policy_archive import ArchiveContents, read_sb3_archive
from .policy_metadata import (
    ObsNormalization,
    check_action_map,
    check_against_env,
    check_normalization,
    read_metadata,
    recorded_shapes,
)
from .untrusted import InputLimitError
from .zoo_config import (
    ACTIVATIONS,
    MAX_PARAMETERS,
    OPTIMIZERS,
    config_wrapper_kwargs,
    policy_kwargs_from_plain,
    policy_kwargs_to_plain,
    policy_parameters,
)

FORMAT = "shipcourse-policy/1"

__all__ = [
    "ACTIVATIONS",
    "FORMAT",
    "OPTIMIZERS",
    "SAFE_GLOBALS",
    "ArchiveContents",
    "NoOptimizer",
    "ObsNormalization",
    "UnsafePolicyError",
    "archive_policy_kwargs",
    "build_policy",
    "check_action_map",
    "check_against_env",
    "check_normalization",
    "config_wrapper_kwargs",
    "parse_flag",
    "pickle_globals",
    "policy_files",
    "policy_kwargs_from_plain",
    "policy_kwargs_to_plain",
    "read_metadata",
    "read_sb3_archive",
    "recorded_shapes",
    "refuse_pickles",
    "unsafe_globals",
]


def policy_files(path: str | Path) -> tuple[Path, Path]:
    """``(STEM.zip, STEM.json)`` for a ``.zip`` path or a stem."""
    path = Path(path)
    zip_path = path if path.suffix == ".zip" else path.with_name(path.name + ".zip")
    return zip_path, zip_path.with_suffix(".json")


def refuse_pickles(zip_path: Path) -> None:
    """Refuse a policy that comes with a pickle file (the old normalization format)."""
    stem = zip_path.with_suffix("")
    for pkl in sorted(stem.parent.glob(f"{stem.name}.*pkl")):
        raise UnsafePolicyError(
            f"refusing {pkl}: pickle files are not loaded (unpickling can run code); convert "
            f"the policy with 'python -m shipcourse.training.convert_policies {zip_path}' on a "
            "machine where it is trusted"
        )


def archive_policy_kwargs(data: dict[str, Any]) -> Any:
    """``policy_kwargs`` of an archive's ``data`` as plain data (its readable copy if pickled)."""
    value = data.get("policy_kwargs")
    if isinstance(value, dict) and ":serialized:" in value:
        # SB3 keeps a readable copy of each first-level entry next to the pickle.
        return {k: v for k, v in value.items() if not k.startswith(":")}
    return value


def build_policy(
    algo: str,
    observation_space: Any,
    action_space: Any,
    policy_kwargs: dict[str, Any],
    state_dict: dict[str, Any],
    use_sde: bool,
    where: Path,
) -> Any:
    """A torch policy of ``algo``'s MlpPolicy class with ``state_dict`` loaded (eval mode), for
    inference only (its optimizer is a :class:`NoOptimizer`).

    The network's size is computed from ``policy_kwargs`` and the spaces and checked against
    :data:`~agents.zoo_config.MAX_PARAMETERS` before anything is built.
    """
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.sac.policies import SACPolicy

    kwargs = dict(policy_kwargs)
    # Whatever optimizer it was trained with: the weights are all inference needs.
    kwargs["optimizer_class"] = NoOptimizer
    kwargs.pop("optimizer_kwargs", None)
    if algo == "ppo":
        cls: Any = ActorCriticPolicy
        kwargs.setdefault("use_sde", use_sde)
    elif algo == "sac":
        cls = SACPolicy
    else:
        raise ValueError(f"{where}: unknown algorithm {algo!r}; valid: ppo, sac")
    obs_dim = int(np.prod(observation_space.shape))
    act_dim = int(np.prod(action_space.shape))
    size = policy_parameters(algo, obs_dim, act_dim, kwargs)
    if size > MAX_PARAMETERS:
        raise InputLimitError(
            f"learned policy file {where}: a {algo} policy with policy_kwargs="
            f"{policy_kwargs_to_plain(policy_kwargs)} has {size:,} parameters, over the limit "
            f"of {MAX_PARAMETERS:,}"
        )
    try:
        policy = cls(observation_space, action_space, lambda _: 0.0, **kwargs)
        policy.load_state_dict(state_dict, strict=True)
    except (TypeError, ValueError, RuntimeError, KeyError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ValueError(
            f"learned policy file {where}: the weights do not fit a {algo} policy with "
            f"policy_kwargs={policy_kwargs_to_plain(policy_kwargs)}: {first}"
        ) from None
    policy.set_training_mode(False)
    return policy


class NoOptimizer:
    """The optimizer of a policy built for inference: SB3's policies construct one in
    ``_build``, and constructing any ``torch.optim.Optimizer`` imports ``torch._dynamo`` (about
    2 s of CPU, once per process). A loaded policy is never trained, so it gets this instead."""

    def __init__(self, params: Any, **kwargs: Any) -> None:
        del params, kwargs  # nothing to optimize

    def step(self, *args: Any, **kwargs: Any) -> None:
        raise RuntimeError("this policy was built for inference: it has no optimizer")

    zero_grad = step


def parse_flag(value: Any, name: str) -> bool:
    """A boolean parameter given as a bool or as text (``true``/``false``, ``1``/``0``)."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    text = str(value).strip().lower()
    if text in ("1", "true", "yes", "on"):
        return True
    if text in ("0", "false", "no", "off"):
        return False
    raise ValueError(f"{name}={value!r}: must be true or false")
