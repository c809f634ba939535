"""RL Zoo-format hyperparameter configs: reading a block and turning it into SB3 arguments."""

from __future__ import annotations

import ast
import importlib.resources
import json
import math
import os
from pathlib import Path
from typing import Any

from agents.action_map import ActionMap
from agents.observation_history import MAX_DEPTH
from agents.untrusted import read_yaml_file
from agents.zoo_config import (
    ACTIVATIONS,
    OPTIMIZERS,
    config_wrapper_kwargs,
    policy_kwargs_from_plain,
)
from ship_course_env.numbers import as_scalar, number_problem
from ship_course_env.scenarios import list_scenarios, scenario_family
from shipcourse.util.cli import one_line

ALGOS = ("ppo", "sac")
VEC_KINDS = ("dummy", "subproc", "native")


def _config_dir() -> Path:
    """``$SHIPCOURSE_CONFIG_DIR`` if set, else the installed package data ``shipcourse.configs``
    (the repository's ``configs/`` folder)."""
    override = os.environ.get("SHIPCOURSE_CONFIG_DIR")
    if override:
        return Path(override)
    return Path(str(importlib.resources.files("shipcourse.configs")))


#: Where :func:`load_config` reads ``ALGO.yml`` without an explicit path.
CONFIG_DIR = _config_dir()


#: ``frigate-turns-random`` -> ``frigate-turns`` (the training package's name for it).
base_scenario = scenario_family


def check_choice(name: str, value: str, allowed: list[str] | tuple[str, ...]) -> None:
    """Raise ``ValueError`` naming ``name`` and the allowed values."""
    if value not in allowed:
        raise ValueError(f"unknown {name} {value!r}; valid: {', '.join(allowed)}")


def load_config(algo: str, scenario: str, path: str | Path | None = None) -> dict[str, Any]:
    """The RL Zoo-format hyperparameter block for ``scenario`` (its base name, else ``default``).

    Returns a copy; ``env_kwargs`` holds env overrides (``scenario`` is the training scenario).
    """
    check_choice("algorithm", algo, ALGOS)
    check_choice("scenario", scenario, list_scenarios())
    path = Path(path) if path is not None else CONFIG_DIR / f"{algo}.yml"
    try:
        # A regular file within the size, depth and (aliases expanded) node limits: the deep
        # copy below cannot blow up.
        blocks = read_yaml_file(path, "config")
    except FileNotFoundError:
        raise ValueError(f"cannot read config {path}: No such file or directory") from None
    if not isinstance(blocks, dict):
        raise ValueError(
            f"config {path}: expected a mapping of blocks, got {type(blocks).__name__}"
        )
    key = base_scenario(scenario)
    if key not in blocks:
        key = "default"
    if key not in blocks or not isinstance(blocks[key], dict):
        raise ValueError(f"config {path} has no block {base_scenario(scenario)!r} and no 'default'")
    block = json.loads(json.dumps(blocks[key]))  # deep copy of plain YAML data
    block["_block"] = key
    return block


def wrapper_kwargs(config: dict[str, Any]) -> dict[str, Any]:
    """Keyword arguments of the :class:`LearnerAction` wrapper named in ``config`` (or ``{}``);
    a malformed ``env_wrapper`` entry is a ``ValueError`` naming it."""
    return config_wrapper_kwargs(config)


NORMALIZE_KEYS = ("norm_obs", "norm_reward", "clip_obs", "clip_reward", "gamma", "epsilon")


def normalize_kwargs(config: dict[str, Any]) -> dict[str, Any] | None:
    """VecNormalize keyword arguments from the RL Zoo ``normalize`` entry (None: no normalization)."""
    value = config.get("normalize", False)
    if value is True:
        return {}
    if not value:
        return None
    if isinstance(value, str):
        try:
            value = ast.literal_eval(value.strip())
        except (SyntaxError, ValueError, TypeError, RecursionError, MemoryError):
            pass  # reported below
    if not isinstance(value, dict):
        raise ValueError(
            f"normalize={config.get('normalize')!r}: must be true/false or a dict of VecNormalize "
            f"kwargs ({', '.join(NORMALIZE_KEYS)})"
        )
    unknown = sorted(set(map(str, value)) - set(NORMALIZE_KEYS))
    if unknown:
        raise ValueError(
            f"normalize: unknown key(s) {unknown}; allowed: {', '.join(NORMALIZE_KEYS)}"
        )
    for key in ("norm_obs", "norm_reward"):
        if key in value and not isinstance(value[key], bool):
            raise ValueError(f"normalize: {key}={value[key]!r}: must be true or false")
    for key in ("clip_obs", "clip_reward", "gamma", "epsilon"):
        if key in value and _number(0.0, low_open=True)(value[key]):
            raise ValueError(f"normalize: {key}={value[key]!r}: must be a number > 0")
    return dict(value)


# ---- hyperparameters: parsed and range-checked, never evaluated ------------------------------
def _finite(value: Any) -> bool:
    """A finite int or float (a YAML integer too large for a float is not)."""
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def _number(low: float, high: float = math.inf, *, low_open: bool = False, integer: bool = False):
    # A hyperparameter's check: the problem with a value (ship_course_env.numbers), or None;
    # every hyperparameter is finite, even where the range has no upper bound.
    def check(value: Any) -> str | None:
        problem = number_problem(value, low, high, low_open=low_open, integer=integer, compact=True)
        if problem is None and not _finite(as_scalar(value)):
            upper = f"{high:g}" if math.isfinite(high) else "finite"
            return f"must be a finite number in {'(' if low_open else '['}{low:g}, {upper}]"
        return problem

    return check


def _or(*checks: Any, text: str):
    def check(value: Any) -> str | None:
        return None if any(c(value) is None for c in checks) else text

    return check


def _literal(*allowed: Any):
    return lambda value: None if value in allowed else f"allowed: {', '.join(map(repr, allowed))}"


def _schedule(value: Any) -> str | None:
    """A positive number, or RL Zoo's linear schedule ``lin_<initial value>``."""
    if isinstance(value, str) and value.startswith("lin_"):
        value = _float_or_none(value[4:])
    if _number(0.0, low_open=True)(value) is None:
        return None
    return "must be a finite number > 0 or lin_<number > 0>"


def _float_or_none(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def _sac_ent_coef(value: Any) -> str | None:
    """SAC's entropy coefficient: a number >= 0, ``auto`` or ``auto_<initial value > 0>``."""
    if value == "auto" or _number(0.0)(value) is None:
        return None
    if isinstance(value, str) and value.startswith("auto_"):
        start = _float_or_none(value[5:])
        if start is not None and math.isfinite(start) and start > 0:
            return None
    return "must be a number >= 0, 'auto' or 'auto_<number > 0>'"


def _train_freq(value: Any) -> str | None:
    if _number(1, integer=True)(value) is None:
        return None
    if (
        isinstance(value, (list, tuple))
        and len(value) == 2
        and _number(1, integer=True)(value[0]) is None
        and value[1] in ("step", "episode")
    ):
        return None
    return "must be an integer >= 1 or [N, step|episode]"


def _mapping(value: Any) -> str | None:
    return None if value is None or isinstance(value, dict) else "must be a mapping"


def _warm_start_check(value: Any) -> str | None:
    from .warm_start import check_entry  # numpy only: no heavy import

    return check_entry(value)


#: Most environment steps of one training run (``n_timesteps``, ``--timesteps``).
MAX_TIMESTEPS = 10**10
#: Most training envs of one run (``n_envs``, ``--n-envs``).
MAX_ENVS = 4096
_INT1 = _number(1, integer=True)
_BOOL = _literal(True, False)
_OPTIONAL_POSITIVE = _or(_literal(None), _number(0.0, low_open=True), text="must be null or > 0")
#: train.py's own keys (RL Zoo's) and each algorithm's SB3 arguments, with their allowed values.
ZOO_KEYS: dict[str, Any] = {
    "n_timesteps": _number(1, MAX_TIMESTEPS),
    "n_envs": _number(1, MAX_ENVS, integer=True),
    "policy": _literal("MlpPolicy"),
    "normalize": lambda v: None,  # checked by normalize_kwargs
    "env_wrapper": lambda v: None,  # checked by wrapper_kwargs
    "env_kwargs": _mapping,
    "policy_kwargs": lambda v: None,  # checked by parse_policy_kwargs
    "_block": lambda v: None,
    "warm_start": lambda v: _warm_start_check(v),
    "observation_history": _number(1, MAX_DEPTH, integer=True),
}
COMMON_KEYS: dict[str, Any] = {
    "learning_rate": _schedule,
    "gamma": _number(0.0, 1.0, low_open=True),
    "use_sde": _BOOL,
    "sde_sample_freq": _number(-1, integer=True),
    "stats_window_size": _INT1,
}
ALGO_KEYS: dict[str, dict[str, Any]] = {
    "ppo": {
        "n_steps": _number(1, 1e6, integer=True),
        "batch_size": _number(2, 1e6, integer=True),
        "n_epochs": _number(1, 1e4, integer=True),
        "gae_lambda": _number(0.0, 1.0),
        "clip_range": _schedule,
        "clip_range_vf": _or(_literal(None), _schedule, text="must be null or > 0"),
        "normalize_advantage": _BOOL,
        "ent_coef": _number(0.0),
        "vf_coef": _number(0.0),
        "max_grad_norm": _number(0.0, low_open=True),
        "target_kl": _OPTIONAL_POSITIVE,
    },
    "sac": {
        "buffer_size": _number(1, 1e8, integer=True),
        "learning_starts": _number(0, integer=True),
        "batch_size": _number(1, 1e6, integer=True),
        "tau": _number(0.0, 1.0, low_open=True),
        "train_freq": _train_freq,
        "gradient_steps": _or(_INT1, _literal(-1), text="must be an integer >= 1 or -1"),
        "optimize_memory_usage": _BOOL,
        "n_steps": _INT1,
        "ent_coef": _sac_ent_coef,
        "target_update_interval": _INT1,
        "target_entropy": _or(
            _literal("auto"), _number(-math.inf), text="must be 'auto' or a finite number"
        ),
        "use_sde_at_warmup": _BOOL,
    },
}


#: Keys whose values SB3 needs as Python ints (a YAML 1e3 is converted).
INTEGER_KEYS = frozenset(
    {"n_envs", "n_steps", "batch_size", "n_epochs", "buffer_size", "learning_starts",
     "gradient_steps", "target_update_interval", "sde_sample_freq", "stats_window_size"}
)  # fmt: skip


def allowed_hyperparameters(algo: str) -> dict[str, Any]:
    """Every config key ``train.py`` accepts for ``algo``, with its check."""
    return {**ZOO_KEYS, **COMMON_KEYS, **ALGO_KEYS[algo]}


def check_hyperparameters(algo: str, config: dict[str, Any], where: str = "config") -> None:
    """Raise ``ValueError`` naming the first unknown or out-of-range key of ``config``."""
    check_choice("algorithm", algo, ALGOS)
    table = allowed_hyperparameters(algo)
    for key, value in config.items():
        if key not in table:
            raise ValueError(
                f"{where}: unknown hyperparameter {key!r} for {algo}; allowed: "
                + ", ".join(k for k in sorted(table) if not k.startswith("_"))
            )
        problem = table[key](value)
        if problem:
            raise ValueError(f"{where}: {key}={value!r}: {problem}")
        if isinstance(value, float) and value.is_integer() and key in INTEGER_KEYS:
            config[key] = int(value)  # 1e3 from YAML: SB3 needs an int
    if algo == "ppo":
        n_steps, n_envs = config.get("n_steps", 2048), config.get("n_envs", 1)
        if not 2 <= n_steps * n_envs <= 1e7:  # the rollout buffer holds n_steps * n_envs steps
            raise ValueError(
                f"{where}: n_steps * n_envs = {n_steps * n_envs}: allowed range is [2, 1e7]"
            )
    normalize_kwargs(config)
    try:
        ActionMap(**wrapper_kwargs(config))
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{where}: env_wrapper LearnerAction: {exc}") from None
    parse_policy_kwargs(config.get("policy_kwargs"))


# RL Zoo's string form of policy_kwargs names torch classes under these prefixes.
_CLASS_PREFIXES = ("", "nn", "th.nn", "torch.nn", "optim", "th.optim", "torch.optim")


def _dotted(node: ast.AST) -> str | None:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        base = _dotted(node.value)
        return None if base is None else f"{base}.{node.attr}"
    return None


def _plain(node: ast.AST) -> Any:
    """The value of an ``ast`` node: literals (``ast.literal_eval``), ``dict(k=v)`` calls, lists,
    tuples, dicts, and class names of the activation/optimizer tables (as their names)."""
    if isinstance(node, ast.Call):
        if _dotted(node.func) != "dict" or node.args or any(k.arg is None for k in node.keywords):
            raise ValueError("only dict(key=value, ...) calls are allowed")
        return {k.arg: _plain(k.value) for k in node.keywords}
    if isinstance(node, ast.Dict):
        if any(k is None for k in node.keys):
            raise ValueError("'**' is not allowed")
        return {_plain(k): _plain(v) for k, v in zip(node.keys, node.values)}
    if isinstance(node, (ast.List, ast.Tuple)):
        items = [_plain(e) for e in node.elts]
        return items if isinstance(node, ast.List) else tuple(items)
    name = _dotted(node)
    if name is not None and name not in ("True", "False", "None"):
        prefix, _, short = name.rpartition(".")
        if prefix in _CLASS_PREFIXES and short in (*ACTIVATIONS, *OPTIMIZERS):
            return short
        raise ValueError(
            f"name {name!r} is not allowed (activations: {', '.join(ACTIVATIONS)}; "
            f"optimizers: {', '.join(OPTIMIZERS)})"
        )
    return ast.literal_eval(node)


def parse_policy_kwargs(value: Any) -> dict[str, Any]:
    """SB3 ``policy_kwargs`` from a config value: a mapping, or RL Zoo's string form
    (``"dict(net_arch=[64, 64], activation_fn=nn.ReLU)"``) parsed with ``ast``, never evaluated.

    Activation functions and optimizers come from named tables; anything else is a
    ``ValueError`` naming ``policy_kwargs``.
    """
    if isinstance(value, str):
        try:
            value = _plain(ast.parse(value.strip(), mode="eval").body)
        except (SyntaxError, ValueError, TypeError, RecursionError, MemoryError) as exc:
            raise ValueError(
                f"policy_kwargs={value!r}: not a plain mapping ({one_line(exc)}); allowed: "
                "dict(key=value, ...) or {key: value} with literal values and "
                "nn.<activation> / optim.<optimizer> names"
            ) from None
    return policy_kwargs_from_plain(value, "policy_kwargs")


def model_kwargs(config: dict[str, Any]) -> dict[str, Any]:
    """The SB3 constructor arguments of a config block (RL Zoo keys that are not SB3's removed)."""
    kwargs = {k: v for k, v in config.items() if k not in ZOO_KEYS}
    for key in ("learning_rate", "clip_range"):
        value = kwargs.get(key)
        if isinstance(value, str) and value.startswith("lin_"):
            # Only here: importing rl_zoo3 pulls in huggingface_hub and httpx (0.5 s).
            from rl_zoo3.utils import linear_schedule

            kwargs[key] = linear_schedule(float(value[4:]))
    if "policy_kwargs" in config:
        kwargs["policy_kwargs"] = parse_policy_kwargs(config["policy_kwargs"])
    if isinstance(kwargs.get("train_freq"), list):
        kwargs["train_freq"] = tuple(kwargs["train_freq"])
    return kwargs
