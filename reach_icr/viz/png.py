"""PNG pictures of grasp spaces and contact regions (like Fig. 3 and Fig. 10 of the seed paper).

Matplotlib is an optional extra (``pip install reach-icr[viz]``); it is imported inside the
functions, with the Agg backend, so the rest of the library never needs it. Functions take plain
arrays (or results) and a path, and write one PNG.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InvalidParameterError, MissingDependencyError

__all__ = ["MissingDependencyError", "plot_contour_regions", "plot_grasp_space_2f"]

#: Marker, colour and label per region set, in drawing order (the paper's Fig. 10b style).
_STYLES = {
    "initial": ("s", "#e6b800", "initial ICR"),
    "extended": ("o", "#1f5fd6", "extended ICR"),
    "optimal": ("D", "#d62728", "optimal ICR"),
}
_BOX_COLOURS = {"initial": "black", "extended": "red", "optimal": "blue"}


def _plt():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:  # pragma: no cover - matplotlib is installed where tests run
        raise MissingDependencyError(
            "pictures need matplotlib: pip install 'reach-icr[viz]' (or pip install matplotlib)"
        ) from None
    return plt


def _cyclic_segments(region, n: int):
    """Split a cyclic interval (index array in cyclic order) into non-wrapping [lo, hi] parts."""
    reg = np.asarray(region, np.int64)
    if reg.size == 0:
        return []
    if reg.size >= n:
        return [(0, n - 1)]
    breaks = np.flatnonzero(np.diff(reg) != 1)
    starts = np.r_[0, breaks + 1]
    ends = np.r_[breaks, reg.size - 1]
    return [(int(reg[s]), int(reg[e])) for s, e in zip(starts, ends, strict=True)]


def plot_grasp_space_2f(valid, path, grasp=None, boxes=None, quality=None, title=None):
    """Picture of a 2-finger grasp space with the initial grasp and region boxes.

    Args:
        valid: ``(N, N)`` bool: valid cells (finger 1 on rows, finger 2 on columns).
        path: PNG file to write.
        grasp: ``(2,)`` int initial grasp, drawn as a cyan point.
        boxes: mapping name -> ``(region_1, region_2)`` index arrays, e.g. ``{"initial": ...,
            "extended": ..., "optimal": ...}``; wrapping intervals are drawn in pieces.
        quality: optional ``(N, N)`` float qualities shown in grey under the valid cells.
        title: figure title.

    Returns:
        The written path.
    """
    v = np.asarray(valid, bool)
    if v.ndim != 2 or v.shape[0] != v.shape[1]:
        raise InvalidParameterError(f"valid must be a square (N, N) array, got shape {v.shape}")
    plt = _plt()
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Rectangle

    n = v.shape[0]
    fig, ax = plt.subplots(figsize=(6, 6))
    if quality is not None:
        ax.imshow(np.asarray(quality, float).T, origin="lower", cmap="Greys", alpha=0.35,
                  extent=(-0.5, n - 0.5, -0.5, n - 0.5))
    ax.imshow(v.T, origin="lower", cmap=ListedColormap(["#fff7c2", "#1b7a3a"]), vmin=0, vmax=1,
              extent=(-0.5, n - 0.5, -0.5, n - 0.5), alpha=0.85)
    for name, regs in (boxes or {}).items():
        if regs is None:
            continue
        colour = _BOX_COLOURS.get(name, "magenta")
        first = True
        for x0, x1 in _cyclic_segments(regs[0], n):
            for y0, y1 in _cyclic_segments(regs[1], n):
                ax.add_patch(Rectangle((x0 - 0.5, y0 - 0.5), x1 - x0 + 1, y1 - y0 + 1, fill=False,
                                       edgecolor=colour, linewidth=2,
                                       label=f"{name} ICR" if first else None))
                first = False
    if grasp is not None:
        ax.plot([grasp[0]], [grasp[1]], "o", color="cyan", markeredgecolor="k", markersize=8,
                label="initial grasp")
    ax.set_xlabel("finger 1: point index")
    ax.set_ylabel("finger 2: point index")
    ax.set_xlim(-0.5, n - 0.5)
    ax.set_ylim(-0.5, n - 0.5)
    if title:
        ax.set_title(title)
    if boxes or grasp is not None:
        ax.legend(loc="upper right", fontsize=8, framealpha=0.9)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def plot_contour_regions(points, path, grasp=None, regions=None, title=None):
    """Picture of a 2D contour with each finger's regions marked.

    Args:
        points: ``(N, 2)`` contour points [m].
        path: PNG file to write.
        grasp: ``(p,)`` int initial contacts (black crosses, numbered by finger).
        regions: mapping name -> sequence of ``p`` index arrays, names among ``initial``,
            ``extended``, ``optimal`` (others get a default style).
        title: figure title.

    Returns:
        The written path.
    """
    pts = np.asarray(points, float)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise InvalidParameterError(f"points must have shape (N, 2), got {pts.shape}")
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 5))
    closed = np.vstack([pts, pts[:1]])
    ax.plot(closed[:, 0], closed[:, 1], "-", color="0.6", linewidth=1)
    ax.plot(pts[:, 0], pts[:, 1], ".", color="0.6", markersize=3)
    # larger sets underneath so that the smaller ones stay visible
    order = [k for k in ("optimal", "extended", "initial") if k in (regions or {})]
    order += [k for k in (regions or {}) if k not in order]
    sizes = {"optimal": 11, "extended": 8, "initial": 5}
    for name in order:
        regs = regions[name]
        if regs is None:
            continue
        marker, colour, label = _STYLES.get(name, ("^", "magenta", name))
        idx = np.unique(np.concatenate([np.asarray(r, np.int64) for r in regs]))
        ax.plot(pts[idx, 0], pts[idx, 1], marker, linestyle="none", color=colour,
                markersize=sizes.get(name, 6),
                markerfacecolor="none" if name != "initial" else colour,
                label=label)
    if grasp is not None:
        g = np.asarray(grasp, np.int64)
        ax.plot(pts[g, 0], pts[g, 1], "kx", markersize=9, label="initial grasp")
        c = pts.mean(axis=0)
        for i, gi in enumerate(g):
            off = pts[gi] - c
            off = 0.08 * np.ptp(pts, axis=0).max() * off / max(np.linalg.norm(off), 1e-12)
            ax.annotate(str(i + 1), pts[gi] + off, ha="center", va="center", fontsize=9)
    ax.set_aspect("equal")
    if title:
        ax.set_title(title)
    ax.legend(loc="best", fontsize=8, framealpha=0.9)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out
