"""Figures: the env's trend render and the trajectory panels of the leaderboard."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from alkyl_gym.util import require

if TYPE_CHECKING:
    from alkyl_gym.config import EnvConfig


def _figure(width: float = 6.4, height: float = 4.0):
    # a bare Figure drawn on its own Agg canvas: pyplot's state and the user's backend untouched
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), dpi=100)


def trend_image(trace: np.ndarray, config: EnvConfig) -> np.ndarray:
    """RGB array (H, W, 3) of T, T_ref and the coolant against time; ``trace`` rows (t, T, T_ref, u)."""
    require("matplotlib", "plots", "render()")
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig = _figure()
    canvas = FigureCanvasAgg(fig)
    ax_t, ax_u = fig.subplots(2, 1, sharex=True)
    t = trace[:, 0] / 60.0
    ax_t.plot(t, trace[:, 1], label="T")
    ax_t.plot(t, trace[:, 2], "k--", lw=1, label="T_ref")
    ax_t.fill_between(t, trace[:, 2] - 1, trace[:, 2] + 1, color="0.9", label="±1 K")
    ax_t.set_ylabel("reactor T [K]")
    ax_t.legend(loc="upper right", fontsize=7)
    ax_u.step(t, trace[:, 3], where="post", color="C1")
    ax_u.axhline(config.u_low, color="0.6", lw=0.8)
    ax_u.axhline(config.u_high, color="0.6", lw=0.8)
    ax_u.set_ylabel("coolant [K]")
    ax_u.set_xlabel("time [min]")
    fig.tight_layout()
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[:, :, :3].copy()
