"""Shared test configuration: Hypothesis profiles and a per-property example count.

Profiles (``HYPOTHESIS_PROFILE`` picks one explicitly; otherwise ``ci`` when ``CI=true``, else
``dev``):

* ``ci``: a fixed example count (``CI_EXAMPLES`` per property) with ``derandomize=True``, so every
  CI run draws the same examples and a failure reproduces exactly; no example database.
* ``dev``: fewer examples, random each run (new inputs every time), failures stored in the local
  example database and replayed first on the next run.
* ``thorough``: many examples, random; for an occasional long hunt
  (``HYPOTHESIS_PROFILE=thorough pytest tests/test_properties.py``).

Properties with expensive examples scale the count down with :func:`examples` so that the whole
suite stays within a few minutes on 2 cores. At the end of a run the terminal summary lists how
many examples each property ran (summed over its parametrizations), and, if
``HYPOTHESIS_COUNTS_FILE`` is set, writes the same counts there as JSON.

Session fixtures shared by several test files (each built once per run, on first use): the tiny
trained policies (:func:`tiny_paper_policy`, :func:`tiny_frigate_policy`) and one local Ray
instance (:func:`ray_local`). The numba kernels are compiled (or loaded from their on-disk
cache) once at the start, so that the subprocesses and worker pools that tests start load the
cache instead of compiling the same kernels again, side by side.
"""

from __future__ import annotations

import json
import os
import random
import re
import sys
from collections import defaultdict
from collections.abc import Iterator
from pathlib import Path
from typing import Any

# Before numpy and torch load (this module is imported first): one thread each for the tests'
# small models, inherited by the subprocesses that tests start; OpenBLAS is set by shipcourse.
os.environ.setdefault("OMP_NUM_THREADS", "1")

import pytest
from hypothesis import HealthCheck, settings

import shipcourse  # noqa: F401  (one OpenBLAS thread: shipcourse/__init__.py)

#: Set by ``tests/mutmut_numba.py``: the env then runs as plain Python (NUMBA_DISABLE_JIT=1),
#: and the slowest value tests use shorter episodes and fewer samples (docs/testing.md).
MUTATION = os.environ.get("SHIPCOURSE_MUTATION", "") == "1"

CI_EXAMPLES = 100
DEV_EXAMPLES = 20
THOROUGH_EXAMPLES = 1000

_COMMON = {
    "deadline": None,  # no timed assertions: a shared 2-core machine has noisy timings
    "suppress_health_check": [HealthCheck.too_slow, HealthCheck.data_too_large],
    "print_blob": True,
}
settings.register_profile(
    "ci", max_examples=CI_EXAMPLES, derandomize=True, database=None, **_COMMON
)
settings.register_profile("dev", max_examples=DEV_EXAMPLES, **_COMMON)
settings.register_profile("thorough", max_examples=THOROUGH_EXAMPLES, **_COMMON)


def _profile_name() -> str:
    explicit = os.environ.get("HYPOTHESIS_PROFILE")
    if explicit:
        return explicit
    return "ci" if os.environ.get("CI", "").strip().lower() in ("true", "1", "yes") else "dev"


PROFILE = _profile_name()
settings.load_profile(PROFILE)


def examples(fraction: float) -> int:
    """``fraction`` of the active profile's example count (at least 5), for expensive properties."""
    return max(5, round(settings().max_examples * fraction))


_SEED: int | None = None  # the session's Hypothesis seed on local (random) runs


@pytest.hookimpl(tryfirst=True)
def pytest_configure(config: pytest.Config) -> None:
    # Local runs draw random examples: fix one seed for the session (unless --hypothesis-seed
    # gives one) and print it, so a failure found here replays exactly, as a CI failure does
    # (CI derandomizes: each property's seed is a digest of the test, the same every run).
    global _SEED
    if settings().derandomize:
        return
    seed = config.getoption("hypothesis_seed", None)
    worker_input = getattr(config, "workerinput", None)  # a pytest-xdist worker
    if worker_input is not None:
        seed = worker_input["hypothesis_seed"]  # the one the controller drew and printed
    elif seed is None:
        seed = random.SystemRandom().randrange(2**32)
    config.option.hypothesis_seed = str(seed)
    _SEED = int(seed)


@pytest.hookimpl(optionalhook=True)
def pytest_configure_node(node: Any) -> None:
    # pytest-xdist, in the controller: every worker draws with the session's one seed.
    node.workerinput["hypothesis_seed"] = _SEED


def _seed_text() -> str:
    if _SEED is None:
        return "derandomized (the same examples every run)"
    return f"{_SEED} (replay: python -m pytest --hypothesis-seed={_SEED} ...)"


def pytest_report_header(config: pytest.Config) -> str:
    s = settings()
    return (
        f"hypothesis profile: {PROFILE!r} (max_examples={s.max_examples}, "
        f"derandomize={s.derandomize}); seed {_seed_text()}"
    )


_COUNTS: dict[str, int] = defaultdict(int)
_PASSING = re.compile(r"(\d+) passing")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo):
    # Hypothesis's pytest plugin leaves a statistics summary on the item after the call phase;
    # the number of passing test cases over its phases is the number of examples that ran.
    outcome = yield
    stats = getattr(item, "hypothesis_statistics", None)
    if call.when == "call" and stats:
        name = item.nodeid.split("[", 1)[0]
        _COUNTS[name] += sum(int(n) for n in _PASSING.findall(stats))
    report = outcome.get_result()
    test = getattr(item, "obj", None)
    if report.failed and call.when == "call" and hasattr(test, "hypothesis"):
        report.sections.append(("hypothesis seed", f"seed {_seed_text()}: {item.nodeid}"))


def pytest_sessionfinish(session: pytest.Session) -> None:
    output = getattr(session.config, "workeroutput", None)  # a pytest-xdist worker
    if output is not None:
        output["hypothesis_counts"] = dict(_COUNTS)


@pytest.hookimpl(optionalhook=True)
def pytest_testnodedown(node: Any, error: Any) -> None:
    # pytest-xdist, in the controller: add up the counts each worker sent back.
    for name, count in getattr(node, "workeroutput", {}).get("hypothesis_counts", {}).items():
        _COUNTS[name] += count


def pytest_terminal_summary(terminalreporter) -> None:
    if not _COUNTS:
        return
    terminalreporter.section(f"hypothesis examples per property (profile {PROFILE!r})")
    for name, count in sorted(_COUNTS.items()):
        terminalreporter.write_line(f"{count:6d}  {name}")
    path = os.environ.get("HYPOTHESIS_COUNTS_FILE")
    if path:
        with open(path, "w", encoding="utf-8") as f:
            json.dump({"profile": PROFILE, "examples": dict(_COUNTS)}, f, indent=2)


# ---- the numba cache, warmed once ----------------------------------------------------------------
def _warm_numba_cache() -> None:
    """Compile (or load) the env's kernels: one step of a single env and of a vector env."""
    import gymnasium as gym
    import numpy as np

    import ship_course_env  # noqa: F401  (registers the env)

    env = gym.make("ShipCourse-v0", scenario="frigate-waves-random")
    env.reset(seed=0)
    env.step(np.zeros(1, np.float32))
    venv = gym.make_vec("ShipCourse-v0", num_envs=2, scenario="paper")
    venv.reset(seed=0)
    venv.step(np.zeros((2, 1), np.float32))
    venv.close()


def _numba_cache_is_current() -> bool:
    """True when every env module with cached kernels has index files (``.nbi``) newer than its
    source in ship_course_env/__pycache__ (numba's default cache place): none on a fresh clone,
    older ones after an edit."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return False  # elsewhere: not checked here
    package = Path(__file__).resolve().parent.parent / "ship_course_env"
    for source in package.glob("*.py"):
        if "cache=True" not in source.read_text(encoding="utf-8"):
            continue
        indexes = list((package / "__pycache__").glob(f"{source.stem}.*.nbi"))
        if not indexes or min(p.stat().st_mtime for p in indexes) < source.stat().st_mtime:
            return False
    return True


def pytest_sessionstart(session: pytest.Session) -> None:
    # numba's ``cache=True`` writes the compiled kernels to ship_course_env/__pycache__ when a
    # process first compiles them; every later process (train.py / evaluate.py subprocesses, the
    # benchmark's forked workers) loads them from there. On a fresh clone two subprocesses or
    # workers started at once would otherwise both compile (about 17 s of CPU each here).
    if MUTATION:  # mutation runs disable the JIT: nothing to compile
        return
    # The pytest-xdist controller warms the cache before it starts the workers, but only where
    # it is not current: loading it takes 1.4 s that no worker would wait for otherwise.
    controller = session.config.pluginmanager.hasplugin("dsession")
    if controller and not hasattr(session.config, "workerinput") and _numba_cache_is_current():
        return
    _warm_numba_cache()


# ---- optional extras ----------------------------------------------------------------------------
def skip_module_without(*modules: str) -> None:
    """Skip the calling test module unless every one of ``modules`` is installed, checked without
    importing them: every pytest-xdist worker collects every module, and importing ray costs
    about a second that only the worker of the ray tests needs."""
    import importlib.util

    missing = [m for m in modules if importlib.util.find_spec(m) is None]
    if missing:
        pytest.skip(f"needs {', '.join(missing)} (the ray extra)", allow_module_level=True)


# ---- a residual agent replayed in its training env ------------------------------------------------
def replay_residual_agent(
    learner: str, law: Any, decisions: int, scale: float, **env_kwargs: Any
) -> tuple[list[Any], Any, Any, dict[str, Any]]:
    """Step a ``learner`` agent (law ``law``, a scripted actor ``scale tanh(sum of feature 8)``)
    on paper-random seed 11 for ``decisions`` decisions, replaying each decision in the training
    env: the training observation must equal what the agent decided on, and no episode end.
    Returns ``(the actor's inputs, the agent, the training env, the last info)``."""
    import gymnasium as gym
    import numpy as np

    from agents.base import Agent
    from agents.residual import POLICY_OBS_SIZE, RESIDUAL_AGENTS
    from shipcourse.training.residual import ResidualVecEnv

    train_env = ResidualVecEnv(law, "paper-random", 1, seed=11, **env_kwargs)
    seen: list[Any] = []

    def actor(x: Any) -> Any:
        seen.append(np.array(x, dtype=np.float32))
        return np.full((len(x), 1), scale * np.tanh(x[:, 8:9].sum()))

    env = gym.make("ShipCourse-v0", scenario="paper-random", **env_kwargs)
    cls = RESIDUAL_AGENTS[learner]
    agent = cls.__new__(cls)  # the agent without a policy file: the actor above decides
    Agent.__init__(agent, env)
    agent.path, agent.metadata, agent.model, agent.obs_rms, agent.law = None, {}, None, None, law
    agent.actor = actor
    agent._feat, agent._out = np.zeros((1, POLICY_OBS_SIZE), dtype=np.float32), np.zeros(1)
    agent.reset()
    obs = train_env.reset()
    obs_e, info = env.reset(seed=11)
    for step in range(decisions * law.hold):
        obs_e, _, _, _, info = env.step(agent.act(obs_e, info))
        if step % law.hold == 0:
            np.testing.assert_allclose(seen[step // law.hold][0], obs[0], rtol=1e-5, atol=1e-6)
            train_env.step_async(agent._held.reshape(1, 1))
            obs, _, done, _ = train_env.step_wait()
            assert not done.any()
    return seen, agent, train_env, info


def train_script() -> Any:
    """The repository's ``train.py`` loaded as a module (its ``main`` and ``run``)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "train", Path(__file__).parent.parent / "train.py"
    )
    train = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(train)
    return train


# ---- shared session fixtures ---------------------------------------------------------------------
def _train(argv: list[str]) -> None:
    pytest.importorskip("stable_baselines3")
    from shipcourse.training.cli import main

    assert main(argv) == 0


#: A 128-step PPO run: 2 envs x 64 steps, one update; one held-out episode.
_TINY_PPO = ["--algo", "ppo", "--timesteps", "128", "--n-envs", "2", "--hp", "n_steps=64",
             "--hp", "batch_size=64", "--eval-episodes", "1", "--no-progress", "--threads", "1"]  # fmt: skip


@pytest.fixture(scope="session")
def tiny_paper_policy(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``best.zip`` of a 128-step PPO run on the paper case (0.05 s episodes) with observation
    and reward normalization and the paper block's action map."""
    out = tmp_path_factory.mktemp("tiny-paper") / "run"
    norm = "normalize={'norm_obs': True, 'norm_reward': True}"
    _train([*_TINY_PPO, "--scenario", "paper", "--env", "horizon=0.05", "--hp", norm,
            "--out", str(out)])  # fmt: skip
    return out / "best.zip"


@pytest.fixture(scope="session")
def tiny_frigate_policy(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``final.zip`` of a 128-step PPO run on frigate-turns (2 s episodes) with observation
    normalization only."""
    out = tmp_path_factory.mktemp("tiny-frigate") / "run"
    norm = "normalize={'norm_obs': True, 'norm_reward': False}"
    _train([*_TINY_PPO, "--scenario", "frigate-turns", "--env", "horizon=2", "--hp", norm,
            "--out", str(out)])  # fmt: skip
    return out / "final.zip"


#: Session fixtures that cost seconds to build: under pytest-xdist their users share a worker.
_SHARED_SESSION_FIXTURES = {
    "tiny_paper_policy": "tiny-policies",
    "tiny_frigate_policy": "tiny-policies",
}


def _xdist_group(item: pytest.Item) -> str | None:
    """The worker group of ``item``: ``ray``; the users of one costly session fixture; the tests
    of a module that share a module-scoped fixture (built once, on one worker, not once per
    worker that runs one of them)."""
    if item.get_closest_marker("ray") is not None or item.get_closest_marker("forks") is not None:
        return "ray"
    for name in item.fixturenames:
        if name in _SHARED_SESSION_FIXTURES:
            return _SHARED_SESSION_FIXTURES[name]
    info = getattr(item, "_fixtureinfo", None)  # pytest's own record of the item's fixtures
    for defs in info.name2fixturedefs.values() if info is not None else ():
        if defs and defs[-1].scope == "module":
            return item.module.__name__
    return None


def _order(item: pytest.Item) -> int:
    # Under pytest-xdist: the ray group first (its forking tests, then its ray tests), so the
    # other worker starts on the rest at once and no worker waits for it at the end. In one
    # process: the ray tests last. Either way no test forks after Ray's threads started.
    ray = item.get_closest_marker("ray") is not None
    forks = item.get_closest_marker("forks") is not None
    if item.config.pluginmanager.hasplugin("xdist") and item.config.getoption("numprocesses"):
        return 0 if forks else (1 if ray else 2)
    return 1 if ray else 0


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    # Under pytest-xdist (``--dist loadgroup``) each group runs on one worker: the ray tests
    # with the tests that fork the pytest process (one Ray instance; the forks before it) and
    # the tests that share a costly fixture.
    if config.pluginmanager.hasplugin("xdist"):
        for item in items:
            group = _xdist_group(item)
            if group is not None:
                item.add_marker(pytest.mark.xdist_group(group))
    items.sort(key=_order)


_FORKED_AFTER_RAY: list[str] = []


def _fork_guard() -> None:
    # A fork of a process that runs Ray's threads can deadlock the child: record it.
    ray = sys.modules.get("ray")
    if ray is not None and getattr(ray, "is_initialized", lambda: False)():
        _FORKED_AFTER_RAY.append(os.environ.get("PYTEST_CURRENT_TEST", "?"))


os.register_at_fork(before=_fork_guard)


@pytest.hookimpl(trylast=True)
def pytest_runtest_teardown(item: pytest.Item) -> None:
    if _FORKED_AFTER_RAY:
        where = _FORKED_AFTER_RAY.pop()
        _FORKED_AFTER_RAY.clear()
        pytest.fail(f"forked after Ray started in this process ({where}): mark it forks")


@pytest.fixture(scope="session")
def ray_local() -> Iterator[Any]:
    """One local Ray instance for the whole run (``ray_session`` joins it instead of starting
    its own): Ray's start-up and its worker processes' imports are paid once."""
    pytest.importorskip("ray")
    from shipcourse.util.cluster import ray_session

    with ray_session("local") as ray:
        yield ray
