"""Pictures of an episode: one frame as an RGB array, a trajectory plot, a GIF animation."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.animation import FuncAnimation, PillowWriter  # noqa: E402

from .config import EnvConfig  # noqa: E402
from .outcomes import CAPTURE_RADIUS, TARGET_RADIUS  # noqa: E402

DEFENDER_COLOUR, ATTACKER_COLOUR = "tab:blue", "tab:red"
VIEW_RADIUS = 70.0


@dataclass
class Trajectory:
    """Poses of every boat at every step of one episode (row 0 of a batch)."""

    n_defenders: int
    agility: float
    x: list[np.ndarray] = field(default_factory=list)
    y: list[np.ndarray] = field(default_factory=list)
    psi: list[np.ndarray] = field(default_factory=list)

    @classmethod
    def start(cls, cfg: EnvConfig, state) -> Trajectory:
        trajectory = cls(cfg.n_defenders, float(state.agility[0]))
        trajectory.record(state)
        return trajectory

    def record(self, state) -> None:
        self.x.append(state.x[0].copy())
        self.y.append(state.y[0].copy())
        self.psi.append(state.psi[0].copy())

    def __len__(self) -> int:
        return len(self.x)


def _draw(ax, trajectory: Trajectory, upto: int, title: str = "") -> None:
    ax.clear()
    ax.add_patch(plt.Circle((0, 0), TARGET_RADIUS, color="tab:green", alpha=0.2, label="target"))
    xs, ys = np.array(trajectory.x[: upto + 1]), np.array(trajectory.y[: upto + 1])
    psis = trajectory.psi[upto]
    n = trajectory.n_defenders
    for boat in range(n + 1):
        colour = ATTACKER_COLOUR if boat == n else DEFENDER_COLOUR
        ax.plot(xs[:, boat], ys[:, boat], color=colour, lw=1, alpha=0.6)
        px, py, heading = xs[-1, boat], ys[-1, boat], psis[boat]
        ax.quiver(px, py, np.cos(heading), np.sin(heading), color=colour, scale=25, width=0.006)
        if boat < n:
            ax.add_patch(plt.Circle((px, py), CAPTURE_RADIUS, fill=False, color=colour, ls="--", lw=0.8))
    ax.set_xlim(-VIEW_RADIUS, VIEW_RADIUS)
    ax.set_ylim(-VIEW_RADIUS, VIEW_RADIUS)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or f"t = {upto * 0.2:.1f} s, L = {trajectory.agility:.2f}")


def render_frame(trajectory: Trajectory, step: int) -> np.ndarray:
    """(H, W, 3) uint8 picture of the episode at `step`."""
    fig, ax = plt.subplots(figsize=(5, 5), dpi=80)
    _draw(ax, trajectory, step)
    fig.canvas.draw()
    frame = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return frame


def save_trajectory_plot(trajectory: Trajectory, path: str | Path, title: str = "") -> Path:
    """Whole episode: target circle, capture radii, trails and final headings."""
    fig, ax = plt.subplots(figsize=(6, 6), dpi=100)
    _draw(ax, trajectory, len(trajectory) - 1, title)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
    return Path(path)


def save_animation(trajectory: Trajectory, path: str | Path, every: int = 2) -> Path:
    """GIF of the episode, one frame every `every` steps."""
    fig, ax = plt.subplots(figsize=(5, 5), dpi=70)
    frames = list(range(0, len(trajectory), every))
    animation = FuncAnimation(fig, lambda i: _draw(ax, trajectory, i), frames=frames)
    animation.save(path, writer=PillowWriter(fps=max(1, 5 // every * 2)))
    plt.close(fig)
    return Path(path)
