"""Rendering: the rig (pulley, cables, payload, counterweight, ideal body) and the error traces, with matplotlib."""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np

from gc_env.sim import dynamics as dyn
from gc_env.sim.params import PlantParams

__all__ = ["Renderer"]

HISTORY = 460  # samples of error trace shown (2 s at 230 Hz)


class Renderer:
    """Draws one frame per call; ``"human"`` shows it in a window, ``"rgb_array"`` returns it (H, W, 3) uint8.

    Pickling (``copy.deepcopy`` of an env, ``AsyncVectorEnv``) keeps the parameters, the mode and the error history
    and drops the matplotlib figure and module, which do not pickle: the copy opens its own figure at its first
    frame."""

    def __init__(self, params: PlantParams, mode: str) -> None:
        self.params = params
        self.mode = mode
        self.errors: deque[tuple[float, float, float]] = deque(maxlen=HISTORY)
        self._open()

    def __getstate__(self) -> dict[str, Any]:
        return {"params": self.params, "mode": self.mode, "errors": self.errors}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.params = state["params"]
        self.mode = state["mode"]
        self.errors = state["errors"]
        self._plt: Any = None  # the figure opens at the next draw
        self.fig: Any = None

    def _open(self) -> None:
        try:
            import matplotlib

            if self.mode == "rgb_array":
                matplotlib.use("Agg", force=False)
            import matplotlib.pyplot as plt
        except ImportError as exc:  # pragma: no cover
            raise ImportError("rendering needs matplotlib: pip install 'gc-env[render]'", name=exc.name) from exc
        self._plt = plt
        mode = self.mode
        self.fig = plt.figure(figsize=(8, 4.5), dpi=80)
        self.ax_rig = self.fig.add_axes((0.02, 0.05, 0.36, 0.9))
        self.ax_err = [self.fig.add_axes((0.5, 0.69 - 0.3 * k, 0.47, 0.24)) for k in range(3)]
        if mode == "human":
            plt.ion()
            self.fig.show()

    def reset(self) -> None:
        self.errors.clear()

    def record(self, info: dict[str, Any]) -> None:
        self.errors.append(
            (
                info["payload_acc"] - info["ideal_acc"],
                info["payload_vel"] - info["ideal_vel"],
                info["payload_pos"] - info["ideal_pos"],
            )
        )

    def draw(self, state: np.ndarray, info: dict[str, Any]) -> np.ndarray | None:
        if self._plt is None:
            self._open()
        p = self.params
        ax = self.ax_rig
        ax.clear()
        s = p.half_stroke
        ax.set_ylim(-s - 0.6, s + 0.9)
        ax.set_aspect("equal", adjustable="datalim")
        ax.axis("off")
        top = s + 0.5
        z = state[dyn.S_Z]
        y = state[dyn.S_Y]
        theta = state[dyn.S_TH]
        ax.add_patch(self._plt.Circle((0, top), 0.28, fill=False, lw=2, color="0.2"))
        ax.plot([0, 0.28 * np.cos(theta)], [top, top + 0.28 * np.sin(theta)], color="0.2", lw=2)
        ax.plot([-0.28, -0.28], [top, z + 0.1], color="tab:blue", lw=1.5)
        ax.plot([0.28, 0.28], [top, -y + 0.1 if p.cable_model == "elastic" else -z + 0.1], color="tab:blue", lw=1.5)
        ax.add_patch(self._plt.Rectangle((-0.48, z - 0.1), 0.4, 0.2, color="tab:orange"))
        ax.add_patch(self._plt.Rectangle((-0.48, state[dyn.S_ZI] - 0.1), 0.4, 0.2, fill=False, ls="--", color="k"))
        ax.add_patch(self._plt.Rectangle((0.1, -y - 0.1), 0.36, 0.2, color="tab:gray"))
        ax.axhline(s, color="r", lw=0.8, ls=":")
        ax.axhline(-s, color="r", lw=0.8, ls=":")
        ax.text(-1.15, top + 0.3, f"t = {state[dyn.S_TIME]:.2f} s   T1 = {info['tension']:.3f} N", fontsize=8)
        ax.text(-0.55, z + 0.15, "payload", fontsize=7)
        ax.text(0.1, -y + 0.15, "counterweight", fontsize=7)
        data = np.array(self.errors) if self.errors else np.zeros((1, 3))
        labels = ("acc error (m/s$^2$)", "vel error (m/s)", "pos error (m)")
        for k, axe in enumerate(self.ax_err):
            axe.clear()
            axe.plot(np.arange(len(data)) / p.sample_rate, data[:, k], lw=0.8)
            axe.set_ylabel(labels[k], fontsize=7)
            axe.tick_params(labelsize=6)
        self.ax_err[-1].set_xlabel("time in window (s)", fontsize=7)
        self.fig.canvas.draw()
        if self.mode == "human":
            self._plt.pause(0.001)
            return None
        buf = np.asarray(self.fig.canvas.buffer_rgba())
        return buf[..., :3].copy()

    def close(self) -> None:
        if self._plt is not None:
            self._plt.close(self.fig)
