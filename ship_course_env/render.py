"""Rendering: a compass with the ship's heading against the desired one, the rudder, and traces.

Drawn with matplotlib's Agg canvas, so ``rgb_array`` works headless; ``human`` shows the same
frame in a matplotlib window when a display is available (and does nothing visible otherwise).
"""

from __future__ import annotations

import math

import numpy as np

from .scenarios import Scenario


class Renderer:
    """Draws frames from the env's history of ``(t, yaw, yaw_ref, rudder)``."""

    def __init__(self, mode: str, scenario: Scenario, size: tuple[int, int] = (640, 320)) -> None:
        import matplotlib

        if mode == "rgb_array":
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            self.fig = Figure(figsize=(size[0] / 80, size[1] / 80), dpi=80)
            FigureCanvasAgg(self.fig)
        else:
            import matplotlib.pyplot as plt

            if matplotlib.get_backend().lower() == "agg":
                plt.ioff()
            else:
                plt.ion()
            self.fig = plt.figure(figsize=(size[0] / 80, size[1] / 80), dpi=80)
        self.mode = mode
        self.scenario = scenario
        self.ax_compass = self.fig.add_axes((0.02, 0.1, 0.35, 0.8), projection="polar")
        self.ax_trace = self.fig.add_axes((0.45, 0.55, 0.52, 0.38))
        self.ax_error = self.fig.add_axes((0.45, 0.1, 0.52, 0.35))

    def draw(
        self, history: list[tuple[float, float, float, float]], rudder_max: float
    ) -> np.ndarray | None:
        t, yaw, ref, rudder = (np.array(c) for c in zip(*history)) if history else ([0.0],) * 4
        ax = self.ax_compass
        ax.clear()
        ax.set_theta_zero_location("N")
        ax.set_theta_direction(-1)
        ax.set_yticks([])
        psi, psi_d = float(yaw[-1]), float(ref[-1])
        ax.plot([psi_d, psi_d], [0.0, 1.0], color="tab:orange", lw=2)
        ax.plot([psi, psi], [0.0, 0.9], color="tab:blue", lw=4)
        ax.plot([psi], [0.9], marker="o", color="tab:blue")
        ax.set_ylim(0.0, 1.05)
        frac = float(rudder[-1]) / rudder_max
        ax.bar(float(yaw[-1]) + math.pi, 0.3, width=0.6 * frac, bottom=0.0, color="tab:red")
        ax.set_title(f"t = {float(t[-1]):.2f} s   rudder {100 * frac:+.0f}%", fontsize=9)
        self.ax_trace.clear()
        self.ax_trace.plot(t, ref, color="tab:orange", label="desired")
        self.ax_trace.plot(t, yaw, color="tab:blue", label="heading")
        self.ax_trace.legend(loc="upper right", fontsize=7)
        self.ax_trace.set_ylabel("rad", fontsize=8)
        self.ax_error.clear()
        self.ax_error.semilogy(
            t, np.abs(np.asarray(yaw) - np.asarray(ref)) + 1e-16, color="tab:red"
        )
        self.ax_error.set_ylabel("|error|", fontsize=8)
        self.ax_error.set_xlabel("t (s)", fontsize=8)
        self.fig.canvas.draw()
        if self.mode == "rgb_array":
            buf = np.asarray(self.fig.canvas.buffer_rgba())
            return np.ascontiguousarray(buf[..., :3])
        import matplotlib.pyplot as plt

        plt.pause(1e-3)
        return None

    def close(self) -> None:
        if self.mode == "human":
            import matplotlib.pyplot as plt

            plt.close(self.fig)
