"""Top view of a bed and a probe run, like the paper's Fig. 6(f)."""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from grains.testbed._log import ProbeLog
from grains.testbed._objects import BuriedBox, BuriedCylinder, BuriedSphere, object_from_spec

__all__ = ["plot_top_view"]


def plot_top_view(
    log: ProbeLog | None = None,
    *,
    bed: Any = None,
    path: str | os.PathLike[str] | None = None,
    ax: Any = None,
    title: str | None = None,
) -> Any:
    """Draws the bed (box), the buried objects, the planned and travelled path, the stop point
    and the contact point, seen from above. Writes a PNG to ``path`` if given. Returns the
    matplotlib Axes. Needs matplotlib (``pip install grains[plot]``).
    """
    try:
        import matplotlib

        if ax is None and path is not None:
            matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from matplotlib import patches
    except ImportError as e:  # pragma: no cover
        raise ImportError("plot_top_view needs matplotlib: pip install 'grains[plot]'") from e

    if bed is not None:
        size = bed.size_m
        objects = list(bed.objects)
        material = bed.material.name
    elif log is not None:
        size = log.meta["size_m"]
        objects = [object_from_spec(o) for o in log.meta["objects"]]
        material = log.meta["material"]["name"]
    else:
        raise ValueError("give a ProbeLog or a bed")
    fig = None
    if ax is None:
        w = 8.0
        fig, ax = plt.subplots(figsize=(w, max(2.5, w * size[1] / size[0] + 0.8)))
    ax.add_patch(patches.Rectangle((0, 0), size[0], size[1], fill=True, fc="#e8d9b0", ec="k", lw=1.5))
    for o in objects:
        if isinstance(o, BuriedCylinder | BuriedSphere):
            ax.add_patch(patches.Circle(o.center_xy_m, o.radius_m, fc="#8b5a2b", ec="k", alpha=0.8))
        elif isinstance(o, BuriedBox):
            hx, hy = o.size_m[0] / 2, o.size_m[1] / 2
            c, s = np.cos(o.yaw_rad), np.sin(o.yaw_rad)
            corners = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]) @ np.array([[c, s], [-s, c]])
            ax.add_patch(patches.Polygon(corners + np.array(o.center_xy_m), fc="#8b5a2b", ec="k", alpha=0.8))
    if log is not None:
        planned = log.meta.get("planned_path_xy_m")
        if planned:
            p = np.asarray(planned)
            ax.plot(p[:, 0], p[:, 1], color="0.6", lw=0.6, ls="--", label="planned path")
        ax.plot(log.xy_m[:, 0], log.xy_m[:, 1], color="tab:blue", lw=0.9, label="probe path")
        ax.plot(*log.xy_m[0], "o", color="tab:blue", ms=5, label="start")
        r = log.meta.get("probe_radius_m", 0.005)
        if log.stop_index is not None:
            xy = log.xy_m[log.stop_index]
            ax.add_patch(patches.Circle(xy, r, fc="tab:red", ec="k", zorder=5))
            lab = "stop (alarm)"
            if log.sensing_range_m is not None:
                lab += f", ζ = {100 * log.sensing_range_m:.1f} cm"
            ax.plot([], [], "o", color="tab:red", label=lab)
        if log.contact_index is not None:
            xy = log.xy_m[log.contact_index]
            lab = "contact (collision)" if log.collided else "contact, after the stop"
            ax.plot(*xy, "X", color="k", ms=9, zorder=6, label=lab)
    ax.set_xlim(-0.01, size[0] + 0.01)
    ax.set_ylim(-0.01, size[1] + 0.01)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or f"GRAINS test bed, {material}: top view")
    ax.legend(loc="upper left", fontsize=7, framealpha=0.9)
    if path is not None:
        (fig or ax.figure).savefig(path, dpi=130, bbox_inches="tight")
    return ax
