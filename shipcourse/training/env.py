"""Training environments: the SB3 ``VecEnv`` adapter over the native vector env and the vectorized,
action-mapped training env of ``train.py`` (``--vec dummy | subproc | native``).

The adapter (``--vec native``):

SB3 resets an env in the same step its episode ends: the returned observation is the new
episode's first one, and the ended episode's last observation is in
``infos[i]["terminal_observation"]``, with ``infos[i]["TimeLimit.truncated"]`` True when the
episode was cut at the horizon rather than ended by a crash. The adapter does this with one
partial reset (``reset_mask``) of the native env after each step, so all N ships are still
stepped by one compiled call.

Per-env ``infos`` are small dicts: building the full single-env info for thousands of ships a
step would cost more than the dynamics. Pass ``info_keys`` to copy chosen keys into them.

Requires the ``train`` extra (stable-baselines3).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper, VecMonitor
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvStepReturn

import ship_course_env
from agents.action_map import ActionMap, LearnerAction
from agents.observation_history import ObservationHistory
from ship_course_env.vector_env import ShipCourseVectorEnv

from .config import VEC_KINDS, check_choice


class ShipCourseSB3VecEnv(VecEnv):
    """SB3 view of a :class:`~ship_course_env.vector_env.ShipCourseVectorEnv`."""

    def __init__(self, venv: ShipCourseVectorEnv, info_keys: Iterable[str] = ()) -> None:
        self.venv = venv
        self.info_keys = tuple(info_keys)
        self._actions: np.ndarray | None = None
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)

    # ---- VecEnv API -------------------------------------------------------------------------
    def reset(self) -> np.ndarray:
        seeds = self._seeds
        seed: int | list[int | None] | None = None if all(s is None for s in seeds) else seeds
        options = self._options[0] if self._options and self._options[0] else None
        if any(o != self._options[0] for o in self._options):
            raise ValueError("per-env reset options differ; the native env takes one options dict")
        obs, info = self.venv.reset(seed=seed, options=options)
        self.reset_infos = self._info_dicts(info, np.ones(self.num_envs, dtype=np.bool_))
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_async() must be called before step_wait()")
        actions = np.asarray(self._actions).reshape(self.num_envs, -1)
        self._actions = None
        everyone = np.ones(self.num_envs, dtype=np.bool_)
        if self.info_keys:
            obs, rewards, terminated, truncated, info = self.venv.step(actions)
            infos = self._info_dicts(info, everyone)
        else:  # no per-env info wanted: skip building the info arrays
            obs, rewards, terminated, truncated = self.venv.step_arrays(actions)
            infos = [{} for _ in range(self.num_envs)]
        return self._end_episodes(obs, rewards, terminated, truncated, infos)

    def step_held(
        self,
        actions: np.ndarray,
        to_env: Callable[[np.ndarray, np.ndarray], np.ndarray],
        repeat: int,
        obs: np.ndarray,
    ) -> VecEnvStepReturn:
        """One decision of ``repeat`` env steps per env, as :class:`LearnerAction` takes it.

        At each step every env gets ``to_env(actions, obs)`` (the action map re-applied to the
        held learner ``actions`` and the current observations ``obs``), the rewards are summed,
        and an env whose episode ends stops there: its last observation is the terminal one and
        it is reset after the decision (the others run on; all ships are still stepped by one
        compiled call).
        """
        if self.info_keys:
            raise ValueError("info_keys: not available with held actions (repeat > 1)")
        n = self.num_envs
        total = np.zeros(n)
        ended = np.zeros(n, dtype=np.bool_)
        last = np.empty_like(obs)
        terminated, truncated = ended.copy(), ended.copy()
        for _ in range(repeat):
            live = ~ended
            obs, rewards, term, trunc = self.venv.step_arrays(
                to_env(actions, obs), defer=ended if ended.any() else None
            )
            total[live] += rewards[live]  # the same float sum as LearnerAction's
            now = term | trunc
            last[now] = obs[now]
            terminated |= term
            truncated |= trunc
            ended |= now
            if ended.all():
                break
        last[~ended] = obs[~ended]
        return self._end_episodes(last, total, terminated, truncated, [{} for _ in range(n)])

    def _end_episodes(
        self,
        obs: np.ndarray,
        rewards: np.ndarray,
        terminated: np.ndarray,
        truncated: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> VecEnvStepReturn:
        dones = terminated | truncated
        if dones.any():
            ended = np.flatnonzero(dones)
            for i in ended:
                infos[i]["terminal_observation"] = obs[i].copy()
                infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            # Same-step reset (SB3's convention); the native env then steps them normally.
            if self.info_keys:
                new_obs, reset_info = self.venv.reset(options={"reset_mask": dones})
                for i, d in zip(ended, self._info_dicts(reset_info, dones, ended)):
                    self.reset_infos[i] = d
            else:
                new_obs = self.venv.reset_done(dones)
            obs[dones] = new_obs[dones]
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        value = getattr(self.venv, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        # One native env serves every index: only a value set for all of them is meaningful.
        if indices is not None and list(self._get_indices(indices)) != list(range(self.num_envs)):
            raise ValueError("set_attr on the native vector env applies to all envs at once")
        setattr(self.venv, attr_name, value)

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._get_indices(indices)]

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None for _ in range(self.num_envs)]

    # ---- internals --------------------------------------------------------------------------
    def _info_dicts(
        self, info: dict[str, Any], mask: np.ndarray, indices: Iterable[int] | None = None
    ) -> list[dict[str, Any]]:
        rows = range(self.num_envs) if indices is None else indices
        if not self.info_keys:
            return [{} for _ in rows]
        present = [k for k in self.info_keys if k in info]
        return [
            {k: info[k][i].item() for k in present if info["_" + k][i] and mask[i]} for i in rows
        ]


def make_sb3_vec_env(
    scenario: str = "paper",
    n_envs: int = 1,
    seed: int | None = None,
    monitor: bool = True,
    info_keys: Iterable[str] = (),
    **overrides: Any,
) -> VecEnv:
    """The native ShipCourse vector env as an SB3 ``VecEnv`` (for PPO, SAC, ... in train.py).

    ``overrides`` are the scenario keywords of ``gymnasium.make("ShipCourse-v0", ...)``. With
    ``seed``, env ``i`` starts from seed ``seed + i`` (as SB3's ``make_vec_env`` does). With
    ``monitor`` (default) the result is wrapped in ``VecMonitor`` so episode returns and lengths
    reach SB3's logger (``ep_rew_mean``), as ``make_vec_env``'s per-env ``Monitor`` would.
    """
    venv = ShipCourseVectorEnv(num_envs=n_envs, scenario=scenario, **overrides)
    env: VecEnv = ShipCourseSB3VecEnv(venv, info_keys=info_keys)
    if seed is not None:
        env.seed(seed)
    if monitor:
        env = VecMonitor(env)
    return env


class VecLearnerAction(VecEnvWrapper):
    """:class:`LearnerAction` for a whole SB3 ``VecEnv`` (the native batched env).

    With ``repeat > 1`` it sits right on the :class:`ShipCourseSB3VecEnv` adapter, which holds
    each env's action for up to ``repeat`` steps (:meth:`ShipCourseSB3VecEnv.step_held`): the
    same transitions as a ``DummyVecEnv`` of :class:`LearnerAction` envs. A ``VecMonitor`` goes
    outside it (episode lengths in decisions, as the per-env ``Monitor`` counts them).
    """

    def __init__(self, venv: VecEnv, action_map: ActionMap) -> None:
        super().__init__(venv)
        if action_map.repeat != 1 and not isinstance(venv, ShipCourseSB3VecEnv):
            raise ValueError(
                f"action map repeat > 1 on a {type(venv).__name__}: needs the native adapter "
                "(ShipCourseSB3VecEnv, make_sb3_vec_env(monitor=False)) right below, or "
                "--vec dummy / subproc"
            )
        self.action_map = action_map
        self._dt = float(venv.get_attr("dt", [0])[0])
        self._rudder_max = float(venv.get_attr("scenario", [0])[0].rudder_max)
        self._obs: np.ndarray | None = None
        self._actions: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        self._obs = self.venv.reset()
        return self._obs

    def step_async(self, actions: np.ndarray) -> None:
        assert self._obs is not None, "reset() before step()"
        if self.action_map.repeat == 1:
            self.venv.step_async(self._to_env(actions, self._obs))
        else:
            self._actions = actions

    def step_wait(self):
        if self.action_map.repeat == 1:
            obs, rewards, dones, infos = self.venv.step_wait()
        else:
            obs, rewards, dones, infos = self.venv.step_held(
                self._actions, self._to_env, self.action_map.repeat, self._obs
            )
            self._actions = None
        self._obs = obs  # after an auto-reset: the new episode's first observation
        return obs, rewards, dones, infos

    def _to_env(self, actions: np.ndarray, obs: np.ndarray) -> np.ndarray:
        return self.action_map.to_env(actions, obs, self._dt, self._rudder_max)


def _history_array(name: str, dtype: type) -> property:
    """The wrapper's ``history.NAME`` array, settable from plain data (the run state's restore)."""

    def get(self: Any) -> np.ndarray:
        return getattr(self.history, name)

    def put(self: Any, value: Any) -> None:
        shape = getattr(self.history, name).shape
        setattr(self.history, name, np.array(value, dtype=dtype).reshape(shape))

    return property(get, put)


class VecObservationHistory(VecEnvWrapper):
    """The policy's observation with memory (:mod:`agents.observation_history`) for a whole SB3
    ``VecEnv``: it sits outside :class:`VecLearnerAction` (the action map reads the env's own
    observation) and inside the ``VecMonitor``. A terminal observation in ``infos`` becomes the
    history observation of the ended episode's last frames; the new episode starts fresh."""

    def __init__(self, venv: VecEnv, depth: int) -> None:
        dt = float(venv.get_attr("dt", [0])[0])
        width = int(np.prod(venv.observation_space.shape))
        self.history = ObservationHistory(venv.num_envs, depth, width, dt)
        bound = self.history.bounds(float(np.max(venv.observation_space.high)))
        space = gym.spaces.Box(-bound, bound, dtype=np.float32)
        super().__init__(venv, observation_space=space)

    # The frames and fresh flags are the wrapper's step-to-step state (a checkpoint's run state).
    frames = _history_array("frames", np.float64)
    fresh = _history_array("fresh", np.bool_)

    def reset(self) -> np.ndarray:
        self.history.restart()
        return self.history.push(self.venv.reset())

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        h = self.history
        for i in np.flatnonzero(dones):
            last = infos[i].get("terminal_observation")
            if last is not None:
                frames = np.concatenate([np.asarray(last, np.float64)[None], h.frames[i, :-1]])
                infos[i]["terminal_observation"] = h.of(frames[None])[0]
        h.restart(np.flatnonzero(dones))
        return h.push(obs), rewards, dones, infos


def env_factory(
    scenario: str, env_kwargs: dict[str, Any], action: dict[str, Any], seed: int
) -> Callable[[], gym.Env]:
    """A thunk building one monitored training env (seeded on its first reset by SB3)."""

    def thunk() -> gym.Env:
        from stable_baselines3.common.monitor import Monitor

        env = gym.make(ship_course_env.ENV_ID, scenario=scenario, **env_kwargs)
        env = LearnerAction(env, **action)
        env.reset(seed=seed)
        env.action_space.seed(seed)
        return Monitor(env)

    return thunk


def make_vec_env(
    scenario: str,
    n_envs: int,
    seed: int,
    vec: str,
    env_kwargs: dict[str, Any],
    action: dict[str, Any],
    history: int = 1,
):
    """``n_envs`` training envs (env ``i`` seeded ``seed + i``) in the chosen vector env; with
    ``history = k > 1`` the policy reads the last ``k`` observations (``--vec native`` only)."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    check_choice("vector env", vec, VEC_KINDS)
    if vec == "native":
        # The monitor outside the action map, as Monitor wraps LearnerAction below.
        native = make_sb3_vec_env(scenario, n_envs=n_envs, seed=seed, monitor=False, **env_kwargs)
        mapped: VecEnv = VecLearnerAction(native, ActionMap(**action))
        if history > 1:
            mapped = VecObservationHistory(mapped, history)
        return VecMonitor(mapped)
    if history > 1:
        raise ValueError(f"observation_history={history}: needs --vec native (got --vec {vec})")
    thunks = [env_factory(scenario, env_kwargs, action, seed + i) for i in range(n_envs)]
    if vec == "subproc" and n_envs > 1:
        return SubprocVecEnv(thunks)
    return DummyVecEnv(thunks)
