"""The exact state of a training run between rollouts, so ``train.py --resume`` continues it
bit for bit: the random generators and the training envs mid-episode.

A checkpoint's model, replay buffer and normalization statistics (SB3's own files) restore what
the learner knows. This module adds what decides the next actions and transitions:

* the generators: torch's, numpy's global one (PPO's minibatch order, SAC's replay sampling),
  Python's, and the model's action space (SAC's random actions before ``learning_starts``);
* the model's last observation, original (unnormalized) observation and episode-start flags, so
  ``learn`` does not reset the envs;
* the training envs: every ship's state, clocks, parameters, noise buffer, episode scenario and
  generator (single envs and the native vector env alike), and the bookkeeping of the wrappers
  (``Monitor``/``VecMonitor`` episode sums, ``VecNormalize``'s discounted returns, the action
  map's last observation, the observation history's frames).

Pickle-free (docs/security.md): one ``.npz`` of plain arrays (read with ``allow_pickle=False``)
holding a JSON description in which the arrays are referenced by name. Scenarios are written as
their dataclass fields and rebuilt only from the known schedule and path classes.
"""

from __future__ import annotations

import dataclasses
import json
import random
from pathlib import Path
from typing import Any

import numpy as np

from agents.action_map import LearnerAction
from ship_course_env.batch import ShipBatch
from ship_course_env.env import ShipCourseEnv
from ship_course_env.paths import CourseChanges, MultiSine
from ship_course_env.scenarios import Scenario
from ship_course_env.schedules import ConstantGain, PaperSinusoid, SlowDown
from ship_course_env.vector_env import ShipCourseVectorEnv
from shipcourse.util.atomic import atomic_write_with

#: The run state's file in a checkpoint folder.
FILE = "last_run_state.npz"
#: Version of the file layout (a reader refuses other versions).
VERSION = 1
#: The dataclasses a scenario is rebuilt from (nothing else is instantiated from a file).
_CLASSES = {
    cls.__name__: cls
    for cls in (Scenario, PaperSinusoid, ConstantGain, SlowDown, MultiSine, CourseChanges)
}
_BIT_GENERATORS = ("PCG64", "PCG64DXSM", "MT19937", "Philox", "SFC64")


class NotCapturable(Exception):
    """The run's envs hold state this module cannot write (e.g. ``--vec subproc``)."""


# ---- plain data <-> JSON + arrays -----------------------------------------------------------
def _split(value: Any, arrays: dict[str, np.ndarray]) -> Any:
    """``value`` as JSON data, its arrays moved into ``arrays`` and referenced by key."""
    if isinstance(value, np.ndarray):
        key = f"a{len(arrays)}"
        arrays[key] = value.copy()
        return {"__array__": key}
    if isinstance(value, dict):
        return {str(k): _split(v, arrays) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_split(v, arrays) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    raise NotCapturable(f"cannot write a {type(value).__name__} into the run state")


def _join(value: Any, arrays: Any) -> Any:
    """The inverse of :func:`_split`."""
    if isinstance(value, dict):
        if set(value) == {"__array__"}:
            return np.array(arrays[value["__array__"]])
        return {k: _join(v, arrays) for k, v in value.items()}
    if isinstance(value, list):
        return [_join(v, arrays) for v in value]
    return value


def scenario_to_plain(scenario: Any) -> Any:
    """A scenario (or schedule, path) as JSON data: class name and fields, tuples tagged."""
    if dataclasses.is_dataclass(scenario) and not isinstance(scenario, type):
        if type(scenario).__name__ not in _CLASSES:
            raise NotCapturable(f"unknown scenario part {type(scenario).__name__}")
        fields = {
            f.name: scenario_to_plain(getattr(scenario, f.name))
            for f in dataclasses.fields(scenario)
        }
        return {"__class__": type(scenario).__name__, **fields}
    if isinstance(scenario, tuple):
        return {"__tuple__": [scenario_to_plain(v) for v in scenario]}
    if isinstance(scenario, np.generic):
        return scenario.item()
    return scenario


def scenario_from_plain(data: Any) -> Any:
    """The inverse of :func:`scenario_to_plain` (only the known dataclasses are built)."""
    if isinstance(data, dict):
        if "__tuple__" in data:
            return tuple(scenario_from_plain(v) for v in data["__tuple__"])
        cls = _CLASSES[data["__class__"]]  # KeyError for anything else: refused
        return cls(**{k: scenario_from_plain(v) for k, v in data.items() if k != "__class__"})
    return data


def _scenario(scenario: Scenario | None) -> Any:
    if scenario is None:
        return None
    plain = scenario_to_plain(scenario)
    # Written as JSON: check now that the file gives back this very scenario.
    if scenario_from_plain(json.loads(json.dumps(plain))) != scenario:
        raise NotCapturable(f"scenario {scenario.name!r} does not survive a JSON round trip")
    return plain


def _generator_state(rng: np.random.Generator | None) -> Any:
    return None if rng is None else rng.bit_generator.state


def _generator(state: Any) -> np.random.Generator | None:
    if state is None:
        return None
    name = state["bit_generator"]
    if name not in _BIT_GENERATORS:
        raise ValueError(f"unknown bit generator {name!r}")
    rng = np.random.Generator(getattr(np.random, name)())
    rng.bit_generator.state = state
    return rng


# ---- the envs -------------------------------------------------------------------------------
def _batch_state(batch: ShipBatch) -> dict[str, Any]:
    return {
        "arrays": batch.row_arrays(),
        "any_noise": batch.any_noise,
        "scenarios": [_scenario(s) for s in batch.scenarios],
    }


def _restore_batch(batch: ShipBatch, state: dict[str, Any], base: Scenario) -> None:
    scenarios = [_same(scenario_from_plain(s), base) for s in state["scenarios"]]
    batch.restore(state["arrays"], scenarios, state["any_noise"])


def _same(scenario: Scenario | None, base: Scenario) -> Scenario | None:
    # A fixed scenario's episodes are the env's scenario object itself: keep that identity (a
    # reset then reuses the parameter row instead of rewriting the same values).
    return base if scenario == base else scenario


def _ship_env_state(env: ShipCourseEnv) -> dict[str, Any]:
    return {
        "rng": _generator_state(env._np_random),
        "seed": env._np_random_seed,
        "episode": _scenario(env._episode),
        "done": bool(env._done),
        "n_steps": getattr(env, "_n_steps", None),
        "batch": _batch_state(env._batch),
    }


def _restore_ship_env(env: ShipCourseEnv, state: dict[str, Any]) -> None:
    env._np_random, env._np_random_seed = _generator(state["rng"]), state["seed"]
    env._episode = _same(scenario_from_plain(state["episode"]), env.scenario)
    env._done = state["done"]
    if state["n_steps"] is not None:
        env._n_steps = state["n_steps"]
    _restore_batch(env._batch, state["batch"], env.scenario)


def _vector_env_state(env: ShipCourseVectorEnv) -> dict[str, Any]:
    return {
        "rngs": [_generator_state(r) for r in env._rngs],
        "episodes": [_scenario(s) for s in env._episodes],
        "autoreset": env._autoreset,
        "started": bool(env._started),
        "batch": _batch_state(env._batch),
    }


def _restore_vector_env(env: ShipCourseVectorEnv, state: dict[str, Any]) -> None:
    env._rngs = [_generator(s) for s in state["rngs"]]
    env._episodes = [_same(scenario_from_plain(s), env.scenario) for s in state["episodes"]]
    env._autoreset[...] = state["autoreset"]
    env._started = state["started"]
    _restore_batch(env._batch, state["batch"], env.scenario)


def _gym_chain(env: Any) -> list[Any]:
    chain = [env]
    while hasattr(env, "env") and env is not env.unwrapped:
        env = env.env
        chain.append(env)
    return chain


def _vec_chain(venv: Any) -> list[Any]:
    from stable_baselines3.common.vec_env import VecEnvWrapper

    chain = [venv]
    while isinstance(venv, VecEnvWrapper):
        venv = venv.venv
        chain.append(venv)
    return chain


def _attributes() -> dict[type, tuple[str, ...]]:
    """The attributes that carry a wrapper's state from one step to the next, by class."""
    from gymnasium.wrappers import OrderEnforcing
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from .env import VecLearnerAction, VecObservationHistory

    return {
        # Monitor's episode times are wall-clock: a resumed run counts its own.
        Monitor: ("rewards", "needs_reset", "episode_returns", "episode_lengths", "total_steps"),
        LearnerAction: ("_obs",),
        OrderEnforcing: ("_has_reset",),
        # obs_rms and ret_rms are in the checkpoint's VecNormalize file; its pickle leaves out
        # the running discounted returns that the reward scaling continues from.
        VecNormalize: ("returns", "old_obs", "old_reward"),
        VecMonitor: ("episode_returns", "episode_lengths", "episode_count"),
        VecLearnerAction: ("_obs",),
        VecObservationHistory: ("frames", "fresh"),
    }


def _level_state(level: Any) -> dict[str, Any]:
    """One level of the env stack: its attributes, or the envs (ships) it holds."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecEnvWrapper

    from .env import ShipCourseSB3VecEnv

    state: dict[str, Any] = {"class": type(level).__name__}
    for cls, names in _attributes().items():
        if isinstance(level, cls):
            state["attributes"] = {name: getattr(level, name, None) for name in names}
    if isinstance(level, ShipCourseEnv):
        state["ship"] = _ship_env_state(level)
    elif isinstance(level, ShipCourseSB3VecEnv):
        state["native"] = _vector_env_state(level.venv)
    elif isinstance(level, DummyVecEnv):
        state["envs"] = [[_level_state(e) for e in _gym_chain(env)] for env in level.envs]
    elif isinstance(level, VecEnv) and not isinstance(level, VecEnvWrapper):
        # e.g. SubprocVecEnv: the envs live in other processes
        raise NotCapturable(f"the state of a {type(level).__name__} is not checkpointed")
    return state


def _restore_level(level: Any, state: dict[str, Any]) -> None:
    from stable_baselines3.common.vec_env import DummyVecEnv

    from .env import ShipCourseSB3VecEnv

    for name, value in state.get("attributes", {}).items():
        if value is not None:  # None: not set yet when captured (VecNormalize's old_obs)
            setattr(level, name, value)
    if isinstance(level, ShipCourseEnv):
        _restore_ship_env(level, state["ship"])
    elif isinstance(level, ShipCourseSB3VecEnv):
        _restore_vector_env(level.venv, state["native"])
    elif isinstance(level, DummyVecEnv):
        for env, chain in zip(level.envs, state["envs"], strict=True):
            for inner, inner_state in zip(_gym_chain(env), chain, strict=True):
                _restore_level(inner, inner_state)
    if hasattr(level, "_reset_seeds"):
        # The model's load seeded the envs for a reset that a continued run never does.
        level._reset_seeds()


# ---- the whole run --------------------------------------------------------------------------
def capture(model: Any) -> dict[str, Any]:
    """The model's generators, last observations and envs, as plain data with arrays."""
    import torch

    # SB3 draws from numpy's legacy global generator (minibatch order, replay samples).
    np_state = np.random.get_state()  # noqa: NPY002
    space_rng = model.action_space._np_random
    return {
        "classes": [type(level).__name__ for level in _vec_chain(model.get_env())],
        "envs": [_level_state(level) for level in _vec_chain(model.get_env())],
        "last_obs": model._last_obs,
        "last_episode_starts": model._last_episode_starts,
        "last_original_obs": getattr(model, "_last_original_obs", None),
        "torch_rng": torch.get_rng_state().numpy(),
        "numpy_rng": {"key": np_state[1], "pos": np_state[2], "gauss": list(np_state[3:])},
        "python_rng": list(random.getstate()),
        "action_space_rng": _generator_state(space_rng),
    }


def restore(model: Any, state: dict[str, Any]) -> None:
    """Put ``model``, its envs and the global generators back into ``state`` (from :func:`capture`)."""
    import torch

    classes = [type(level).__name__ for level in _vec_chain(model.get_env())]
    if classes != state["classes"]:
        raise ValueError(f"the training envs are {classes}, the checkpoint's {state['classes']}")
    for level, level_state in zip(_vec_chain(model.get_env()), state["envs"], strict=True):
        _restore_level(level, level_state)
    model._last_obs = state["last_obs"]
    model._last_episode_starts = state["last_episode_starts"]
    if hasattr(model, "_last_original_obs"):
        model._last_original_obs = state["last_original_obs"]
    # The generators last: nothing above draws from them.
    torch.set_rng_state(torch.from_numpy(np.ascontiguousarray(state["torch_rng"], dtype=np.uint8)))
    rng = state["numpy_rng"]
    has_gauss, gauss = rng["gauss"]
    key = rng["key"].astype(np.uint32)
    np.random.set_state(("MT19937", key, rng["pos"], has_gauss, gauss))  # noqa: NPY002
    version, internal, gauss_next = state["python_rng"]
    random.setstate((version, tuple(internal), gauss_next))
    if state["action_space_rng"] is not None:
        model.action_space._np_random = _generator(state["action_space_rng"])


def save(model: Any, path: str | Path, meta: dict[str, Any]) -> None:
    """Write :func:`capture` of ``model`` and ``meta`` (plain data) to ``path`` (``.npz``), atomically.

    Raises :class:`NotCapturable` when the envs cannot be written (then nothing is written)."""
    arrays: dict[str, np.ndarray] = {}
    data = {"version": VERSION, "meta": _plain(meta), "state": _split(capture(model), arrays)}
    text = json.dumps(data, allow_nan=True).encode()
    arrays["__json__"] = np.frombuffer(text, dtype=np.uint8)
    atomic_write_with(path, lambda name: np.savez(name, **arrays), suffix=".npz")


def load(path: str | Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """``(meta, state)`` from a file written by :func:`save` (no pickle is read)."""
    with np.load(path, allow_pickle=False) as npz:
        data = json.loads(npz["__json__"].tobytes().decode())
        if data.get("version") != VERSION:
            raise ValueError(
                f"{path}: run state version {data.get('version')!r}, expected {VERSION}"
            )
        return data["meta"], _join(data["state"], npz)


def resume(model: Any, path: Path, env_spec: dict[str, Any] | None) -> str:
    """Restore the run state in ``path`` into a just-loaded ``model`` when it belongs to this
    checkpoint and these envs; returns what the resumed run continues (for its message)."""
    fresh = "the envs start new episodes"
    if not path.exists():
        return f"{fresh} (the checkpoint has no run state: an interrupt's or an older version's)"
    meta, state = load(path)
    if meta.get("num_timesteps") != model.num_timesteps:
        return f"{fresh} (the run state is of step {meta.get('num_timesteps')}, not the model's)"
    if meta.get("env") != _plain(env_spec):
        return f"{fresh} (the training envs differ from the checkpoint's)"
    restore(model, state)
    return "the envs, episodes and random generators continue where the checkpoint left them"


def _plain(value: Any) -> Any:
    return json.loads(json.dumps(value, default=str))
