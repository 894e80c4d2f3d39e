"""Matplotlib figures of a run: pressure snapshots, probe traces, an animation.

All functions take a :class:`jaxmps.io.Run` (from ``simulate`` or ``io.load``) and write PNG (or
GIF) files; they use the non-interactive Agg backend unless a backend is already active.
"""
from __future__ import annotations

import os

import matplotlib

if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline"):
    matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from jaxmps.core.state import Kind, Surface  # noqa: E402


def _limits(run):
    pos = run.frames["position"]
    act = run.frames["active"]
    p = pos[act]
    return (p[:, 0].min(), p[:, 0].max()), (p[:, 1].min(), p[:, 1].max())


def snapshot(run, frame: int, ax=None, vmax: float | None = None, mark_surface: bool = True):
    """Scatter of frame ``frame`` coloured by pressure (Pa); surface particles ringed in red,
    walls grey, dummies light grey. Returns the scatter artist."""
    ax = ax or plt.gca()
    pos = run.frames["position"][frame]
    p = run.frames["pressure"][frame]
    act = run.frames["active"][frame]
    kind = run.kind
    fluid = act & (kind == Kind.FLUID)
    wall = act & (kind == Kind.WALL)
    dummy = act & (kind == Kind.DUMMY)
    size = max(1.0, 4e4 / max(len(pos), 1) ** 1.0)
    ax.scatter(pos[dummy, 0], pos[dummy, 1], s=size, c="0.85", linewidths=0)
    vmax = vmax or max(float(np.percentile(p[fluid | wall], 99)) if np.any(fluid | wall) else 1.0, 1.0)
    sc = ax.scatter(pos[fluid | wall, 0], pos[fluid | wall, 1], s=size, c=p[fluid | wall],
                    cmap="viridis", vmin=0.0, vmax=vmax, linewidths=0)
    if mark_surface and "surface" in run.frames:
        surf = fluid & (run.frames["surface"][frame] == Surface.SURFACE)
        ax.scatter(pos[surf, 0], pos[surf, 1], s=size * 1.8, facecolors="none",
                   edgecolors="red", linewidths=0.4)
    ax.set_aspect("equal")
    ax.set_title(f"t = {run.frames['time'][frame]:.3f} s")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    return sc


def snapshots(run, times=None, path: str | None = None, ncols: int = 3):
    """Grid of pressure snapshots at ``times`` (s; default: six evenly spaced frames)."""
    ft = run.frames["time"]
    if times is None:
        frames = np.unique(np.linspace(0, len(ft) - 1, min(6, len(ft))).astype(int))
    else:
        frames = [int(np.argmin(np.abs(ft - t))) for t in times]
    nrows = int(np.ceil(len(frames) / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(4 * ncols, 3.6 * nrows), squeeze=False)
    fluid = run.kind == Kind.FLUID
    vmax = max(float(np.percentile(run.frames["pressure"][:, fluid], 99)), 1.0)
    for ax, f in zip(axes.flat, frames):
        sc = snapshot(run, f, ax=ax, vmax=vmax)
    for ax in list(axes.flat)[len(frames):]:
        ax.axis("off")
    fig.colorbar(sc, ax=axes, label="pressure (Pa)", shrink=0.8)
    fig.suptitle(f"{run.case} ({run.model}): pressure, surface particles ringed red")
    if path:
        fig.savefig(path, dpi=110)
        plt.close(fig)
    return fig


def probe(run, name: str, path: str | None = None, ax=None, label: str | None = None):
    """One probe against time."""
    t, v = run.probes[name]
    own = ax is None
    if own:
        fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(t, v, lw=0.8, label=label or run.model)
    units = run.probe_info.get(name, {}).get("units", "")
    ax.set_xlabel("t (s)")
    ax.set_ylabel(f"{name} ({units})")
    ax.grid(alpha=0.3)
    if own:
        ax.set_title(f"{run.case}: {name}")
        fig.tight_layout()
        if path:
            fig.savefig(path, dpi=110)
            plt.close(fig)
    return ax


def movie(run, path: str, fps: int = 10):
    """Animated GIF of all frames coloured by pressure."""
    from matplotlib.animation import FuncAnimation, PillowWriter

    fig, ax = plt.subplots(figsize=(6, 5))
    fluid = run.kind == Kind.FLUID
    vmax = max(float(np.percentile(run.frames["pressure"][:, fluid], 99)), 1.0)
    (xl, zl) = _limits(run)

    def draw(i):
        ax.clear()
        snapshot(run, i, ax=ax, vmax=vmax)
        ax.set_xlim(*xl)
        ax.set_ylim(*zl)

    anim = FuncAnimation(fig, draw, frames=len(run.frames["time"]))
    anim.save(path, writer=PillowWriter(fps=fps))
    plt.close(fig)
    return path


def plot_run(run, out_dir: str, movie_too: bool = False) -> list[str]:
    """Every standard figure of a run into ``out_dir``; returns the paths written."""
    os.makedirs(out_dir, exist_ok=True)
    paths = []
    if run.frames.get("time") is not None and len(run.frames["time"]):
        p = os.path.join(out_dir, "snapshots.png")
        snapshots(run, path=p)
        paths.append(p)
    for name in run.probes:
        p = os.path.join(out_dir, f"probe_{name}.png")
        probe(run, name, path=p)
        paths.append(p)
    if run.diagnostics.get("cg_iterations") is not None and len(run.diagnostics["cg_iterations"]):
        fig, axes = plt.subplots(1, 2, figsize=(10, 3.2))
        axes[0].plot(run.diagnostics["cg_iterations"], lw=0.8)
        axes[0].set_xlabel("step")
        axes[0].set_ylabel("CG iterations")
        axes[1].plot(run.diagnostics["courant"], lw=0.8)
        axes[1].set_xlabel("step")
        axes[1].set_ylabel("Courant number")
        fig.tight_layout()
        p = os.path.join(out_dir, "diagnostics.png")
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    if movie_too:
        paths.append(movie(run, os.path.join(out_dir, "movie.gif")))
    return paths
