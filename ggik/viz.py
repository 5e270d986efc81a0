"""Pictures: sampled solution sets as stick figures, and error histograms.

Uses matplotlib's object-oriented API on the Agg canvas (no pyplot, no global backend change),
so it works headless and inside servers. Stick figures come from the point graph
(:func:`ggik.graph.points`): the chain p0 → p1 → … → pn of joint origins, with a short segment
p_i → q_i along each joint axis, drawn in the robot's canonical frame F0.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import torch

__all__ = ["chain_points", "plot_solution_set", "solution_sets_figure", "error_histograms_figure",
           "save_figure"]  # fmt: skip


def _figure(width: float, height: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def chain_points(robot, q: torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
    """Joint origins and axis tips of configurations, from the point graph.

    Args:
        q: (S, dof) configurations.
    Returns:
        origins (S, dof+1, 3) = p0..pn and axis tips (S, dof+1, 3) = q0..qn, in F0.
    """
    from .graph import points

    n = robot.dof
    pos = points(robot, q.to(device=robot.lower.device, dtype=torch.float64))
    p_idx = [0] + [4 + 2 * i for i in range(n)]
    q_idx = [3] + [5 + 2 * i for i in range(n)]
    pos = pos.detach().cpu().numpy()
    return pos[:, p_idx], pos[:, q_idx]


def plot_solution_set(
    ax,
    robot,
    q: torch.Tensor,
    T_goal: torch.Tensor | None = None,
    success: torch.Tensor | None = None,
    title: str | None = None,
    axis_length: float = 0.05,
) -> None:
    """Draw solutions of one goal on a 3-D axes, overlaid.

    Args:
        ax: a matplotlib 3-D axes.
        q: (S, dof) solutions.
        T_goal: (4, 4) goal in the base frame (drawn as a frame), optional.
        success: (S,) bool; successful solutions are drawn in colour, others in grey.
        axis_length: length of the drawn joint-axis segments and goal-frame arrows (m).
    """
    from matplotlib import colormaps

    robot = _cpu_double(robot)
    origins, tips = chain_points(robot, q.detach().cpu().double())
    S = origins.shape[0]
    ok = np.ones(S, dtype=bool) if success is None else success.detach().cpu().numpy()
    cmap = colormaps["viridis"]
    for s in range(S):
        color = cmap(s / max(1, S - 1)) if ok[s] else (0.6, 0.6, 0.6, 0.5)
        alpha = 0.8 if ok[s] else 0.35
        o = origins[s]
        ax.plot(o[:, 0], o[:, 1], o[:, 2], "-o", color=color, alpha=alpha, lw=1.2, ms=2)
        axis_dir = tips[s] - o
        seg = o + axis_length * axis_dir
        for a, b in zip(o, seg, strict=True):
            ax.plot([a[0], b[0]], [a[1], b[1]], [a[2], b[2]], color=color, alpha=alpha, lw=0.6)
    extent = [origins.reshape(-1, 3)]
    if T_goal is not None:
        T = robot.canonical_from_base(torch.as_tensor(T_goal).detach().cpu().double())
        t = T[:3, 3].numpy()
        for k, c in enumerate(("r", "g", "b")):
            d = T[:3, k].numpy() * 2 * axis_length
            ax.plot([t[0], t[0] + d[0]], [t[1], t[1] + d[1]], [t[2], t[2] + d[2]], c, lw=2)
        ax.scatter([t[0]], [t[1]], [t[2]], color="k", s=20, marker="x")
        extent.append(t[None])
    pts = np.concatenate(extent)
    center = (pts.max(0) + pts.min(0)) / 2
    half = max(float((pts.max(0) - pts.min(0)).max()) / 2, 0.1) * 1.1
    ax.set_xlim(center[0] - half, center[0] + half)
    ax.set_ylim(center[1] - half, center[1] + half)
    ax.set_zlim(center[2] - half, center[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x (m)", fontsize=7)
    ax.set_ylabel("y (m)", fontsize=7)
    ax.set_zlabel("z (m)", fontsize=7)
    ax.tick_params(labelsize=6)
    if title:
        ax.set_title(title, fontsize=9)


def _cpu_double(robot):
    if robot.lower.device.type == "cpu":
        return robot
    import copy

    return copy.deepcopy(robot).cpu()


def solution_sets_figure(entries: Sequence[Mapping], columns: int = 3):
    """One 3-D panel per entry ``{robot, q (S, dof), T_goal (4, 4), success (S,), title}``."""
    n = len(entries)
    columns = max(1, min(columns, n))
    rows = (n + columns - 1) // columns
    fig = _figure(4.0 * columns, 3.8 * rows)
    for i, e in enumerate(entries):
        ax = fig.add_subplot(rows, columns, i + 1, projection="3d")
        plot_solution_set(
            ax, e["robot"], e["q"], e.get("T_goal"), e.get("success"), title=e.get("title")
        )
    return fig


def error_histograms_figure(errors: Mapping[str, Mapping[str, torch.Tensor]], title: str = ""):
    """Histograms of sample errors per robot: ``errors[robot] = {pos_mm, rot_deg}`` tensors
    of any shape (flattened); a log-spaced x axis, one outline per robot."""
    fig = _figure(10, 3.6)
    axes = [fig.add_subplot(1, 2, k + 1) for k in range(2)]
    for ax, key, unit in ((axes[0], "pos_mm", "position error (mm)"),
                          (axes[1], "rot_deg", "rotation error (deg)")):  # fmt: skip
        values = {name: e[key].detach().double().flatten().cpu().numpy() for name, e in
                  errors.items() if key in e}  # fmt: skip
        finite = np.concatenate([v[np.isfinite(v)] for v in values.values()] or [np.ones(1)])
        lo = max(float(finite[finite > 0].min()) if (finite > 0).any() else 1e-3, 1e-6)
        hi = max(float(finite.max()), lo * 10)
        bins = np.logspace(np.log10(lo), np.log10(hi), 40)
        for name, v in values.items():
            ax.hist(np.clip(v, lo, hi), bins=bins, histtype="step", lw=1.4, label=name)
        ax.set_xscale("log")
        ax.set_xlabel(unit)
        ax.set_ylabel("samples")
        ax.legend(fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


def save_figure(fig, path: str | Path, dpi: int = 120) -> Path:
    """Write a figure made here to a PNG (or any format matplotlib knows by suffix)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    return path
