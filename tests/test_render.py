"""Incremental rendering: frames of a fixed size that follow the episode, and video recording."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import ship_course_env  # noqa: F401  (registers ShipCourse-v0)


def test_rgb_frames_follow_the_episode():
    env = gym.make("ShipCourse-v0", scenario="frigate-turns", render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    frames = []
    for _ in range(150):  # through the first course change at 10 s
        env.step(np.array([0.5], dtype=np.float32))
        frames.append(env.render())
    assert first.shape == (320, 640, 3) and first.dtype == np.uint8
    assert all(f.shape == first.shape for f in frames)
    assert not np.array_equal(frames[0], frames[-1])  # needles and traces moved
    # frames are independent copies, not views of one canvas buffer
    assert not np.shares_memory(frames[-1], frames[-2])
    env.close()


@pytest.mark.slow
def test_record_video(tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = gym.make("ShipCourse-v0", scenario="frigate-turns", horizon=4.0, render_mode="rgb_array")
    env = RecordVideo(env, str(tmp_path), episode_trigger=lambda k: True, disable_logger=True)
    env.reset(seed=0)
    done = False
    while not done:
        *_, term, trunc, _ = env.step(np.array([0.2], dtype=np.float32))
        done = term or trunc
    env.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert videos and videos[0].stat().st_size > 0


def test_human_mode_without_a_display_warns_once_naming_rgb_array(monkeypatch):
    import warnings

    import matplotlib

    from ship_course_env import render

    monkeypatch.setattr(render, "_warned", False)
    assert render.headless(matplotlib.get_backend())  # the suite runs on Agg
    env = gym.make("ShipCourse-v0", scenario="frigate-turns", horizon=1.0, render_mode="human")
    with pytest.warns(UserWarning, match="rgb_array"):
        env.reset(seed=0)  # human mode draws at reset
    env.close()
    env = gym.make("ShipCourse-v0", scenario="frigate-turns", horizon=1.0, render_mode="human")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the second env says nothing more
        env.reset(seed=0)
    env.close()
