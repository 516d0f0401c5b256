"""Figures of cross-sections, like the paper's: border poses coloured by the
condition that makes them out, winch points marked, axes in metres."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError
from ..model import conditions as cond
from ..model.cable import tension_at_winch
from ..model.robot import Robot
from ..section.border import CrossSection

if TYPE_CHECKING:
    from ..certify.cells import SectionCells
    from ..certify.poses import SectionCertificates


def case_title(section: CrossSection) -> str:
    optional = [c for c in section.conditions if c not in ("singular", "no_solution")]
    case = "singularity / no IK" + "".join(f" + {c}" for c in optional)
    return (
        f"{section.robot}: z = {section.altitude:.2f} m, alpha = {section.alpha * 100:g} cm\n"
        f"outside conditions: {case}"
    )


#: Extents of a section figure: the workspace's border (zoomed, the winches in
#: an inset) or the whole robot (the winches' footprint).
EXTENTS = ("workspace", "robot")


def plot_section(section: CrossSection, robot: Robot, path: str | Path, *, dpi: int = 150,
                 extent: str = "workspace", certificates: SectionCertificates | None = None,
                 cells: SectionCells | None = None) -> Path:
    """Write a figure of the border of ``section``; returns the path.

    ``extent`` "workspace" zooms on the border poses (with a margin), the robot's
    winches and the zoomed frame in an inset; "robot" spans the winches.  The
    legend sits outside the data; colours are colour-blind safe (conditions.py).
    ``certificates`` (certify.certify_section's): the in poses whose solution is
    not certified are drawn hollow, black-edged.  ``cells``
    (certify.cells.certify_section_cells's): the cells shaded under the border,
    certified in / certified out / undecided, their areas in the legend.
    """
    if extent not in EXTENTS:
        raise InputError(f"extent: got {extent!r}, expected one of {', '.join(EXTENTS)}")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9.0, 6.5))
    marker = max(1.0, min(12.0, 6000.0 / max(1, len(section.x))))
    inside = section.inside
    uncertified = np.zeros(len(section.x), dtype=bool)
    if certificates is not None:
        uncertified = np.array([c is not None and not c.certified for c in certificates.poses], dtype=bool)
        inside = inside & ~uncertified
    if cells is not None:
        _draw_cells(ax, cells)
    if np.any(inside):
        label = f"in, certified ({inside.sum()})" if certificates is not None else f"in ({inside.sum()})"
        ax.scatter(section.x[inside], section.y[inside], s=marker, c=cond.IN_COLOUR, label=label,
                   linewidths=0, zorder=2)
    if np.any(uncertified):
        ax.scatter(section.x[uncertified], section.y[uncertified], s=4 * marker, facecolors="none",
                   edgecolors="k", linewidths=0.6, label=f"in, not certified ({uncertified.sum()})", zorder=2)
    for c in cond.TABLE + tuple(
        cond.Condition(n, n) for n in sorted(set(section.condition)) if n not in cond.BY_NAME and n != "none"
    ):
        picked = section.condition == c.name
        if np.any(picked):
            ax.scatter(section.x[picked], section.y[picked], s=marker, c=c.colour,
                       label=f"out: {c.name} ({picked.sum()})", linewidths=0, zorder=2)
    colours = {c.name: c.colour for c in cond.TABLE}
    if section.polygons is not None:
        drawn = set()
        for line in section.polygons.polylines:
            v = np.vstack([line.vertices, line.vertices[:1]]) if line.closed else line.vertices
            label = None if line.condition in drawn else f"border: {line.condition}"
            drawn.add(line.condition)
            # Under the dots, thin: the poses stay visible.
            ax.plot(v[:, 0], v[:, 1], lw=0.8, alpha=0.8, color=colours.get(line.condition, "#F0E442"),
                    label=label, zorder=1)
        ax.plot([], [], " ", label=f"area {section.polygons.area:.3f} m²")
    ax.plot(*section.start, marker="*", ms=12, c="gold", mec="k", ls="none", label="start pose", zorder=3)
    _draw_obstacles(ax, robot, section.altitude)
    winches = robot.winches[:, :2]
    if extent == "robot" or len(section.x) == 0:
        _draw_winches(ax, winches)
    else:
        x0, x1 = section.x.min(), section.x.max()
        y0, y1 = section.y.min(), section.y.max()
        pad = 0.08 * max(x1 - x0, y1 - y0, 10 * section.alpha)
        ax.set_xlim(x0 - pad, x1 + pad)
        ax.set_ylim(y0 - pad, y1 + pad)
        inset = ax.inset_axes([1.03, 0.0, 0.34, 0.34])
        _draw_winches(inset, winches, fontsize=6)
        if section.polygons is not None:
            for line in section.polygons.polylines:
                inset.plot(line.vertices[:, 0], line.vertices[:, 1], lw=0.8,
                           color=colours.get(line.condition, "#F0E442"))
        inset.add_patch(plt.Rectangle((x0 - pad, y0 - pad), x1 - x0 + 2 * pad, y1 - y0 + 2 * pad, fill=False,
                                      ec="k", lw=0.8, ls="--"))
        inset.set_aspect("equal")
        inset.set_title("winches; dashed: this view", fontsize=7)
        inset.tick_params(labelsize=6)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_title(case_title(section), fontsize=10)
    legend = ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.03, 1.0), borderaxespad=0.0)
    for handle in legend.legend_handles:
        if hasattr(handle, "set_sizes"):
            handle.set_sizes([30.0])
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return path


def _draw_obstacles(ax, robot: Robot, altitude: float) -> None:
    """The robot file's obstacles, seen from above: hatched where they reach the
    section's altitude, dashed outlines where they lie wholly above or below it
    (their cables may still pass through them)."""
    import matplotlib.pyplot as plt

    for o in robot.obstacles:
        n = o.numbers
        low, high = (n[2], n[5]) if o.shape == "box" else (n[3], n[4])
        across = low <= altitude <= high
        style = dict(fill=False, ec="#444444", lw=1.0, ls="-" if across else "--", hatch="///" if across else None,
                     zorder=1, label=f"obstacle {o.name} (z {low:g} to {high:g} m)")
        if o.shape == "box":
            ax.add_patch(plt.Rectangle((n[0], n[1]), n[3] - n[0], n[4] - n[1], **style))
        else:
            ax.add_patch(plt.Circle((n[0], n[1]), n[2], **style))


#: Shading of the certified cells: status -> (colour, opacity, legend text).
CELL_SHADES = {"in": (cond.IN_COLOUR, 0.35, "cells certified in"), "out": ("#555555", 0.35, "cells certified out"),
               "undecided": ("#BBBBBB", 0.25, "cells undecided")}


def _draw_cells(ax, cells: SectionCells) -> None:
    """The certified cells as squares under everything else, one colour per status."""
    from matplotlib.collections import PolyCollection

    leaves = cells.leaves
    keys = {"in": "certified_area", "out": "certified_out_area", "undecided": "undecided_area"}
    for status, (colour, opacity, text) in CELL_SHADES.items():
        chosen = [leaf for leaf in leaves if leaf.status == status]
        if not chosen:
            continue
        squares = [[(c.x - c.half_width, c.y - c.half_width), (c.x + c.half_width, c.y - c.half_width),
                    (c.x + c.half_width, c.y + c.half_width), (c.x - c.half_width, c.y + c.half_width)]
                   for c in chosen]
        area = getattr(cells.summary, keys[status])
        ax.add_collection(PolyCollection(squares, facecolors=colour, edgecolors="none", alpha=opacity, zorder=0,
                                         label=f"{text}: {area:.3f} m²"))


def _draw_winches(ax, winches: np.ndarray, fontsize: int = 8) -> None:
    ax.scatter(winches[:, 0], winches[:, 1], marker="^", s=40, c="#999999", edgecolors="k",
               label="winch points A_i", zorder=3)
    for i, (x, y) in enumerate(winches):
        ax.annotate(f"A{i + 1}", (x, y), textcoords="offset points", xytext=(4, 4), fontsize=fontsize)


def write_csv(section: CrossSection, robot: Robot, path: str | Path) -> Path:
    """One row per border pose: x, y [m], status, condition, violated, then its
    IK solution: fx, fz [N], rest length [m], tension at the winch [N]; empty
    cells for a pose without a solution of its own (singular, no_solution: the
    solution it was tried from is a neighbour's, not its own); a crane's
    (3 to 5 cables) then the platform's roll, pitch, yaw [rad] there."""
    w = robot.cable_weights
    header = ["x_m", "y_m", "status", "condition", "violated"]
    for name, unit in (("fx", "N"), ("fz", "N"), ("rest_length", "m"), ("tension_at_winch", "N")):
        header += [f"{name}_{i + 1}_{unit}" for i in range(robot.n_cables)]
    orientation = section.orientation
    if orientation is not None:
        header += ["roll_rad", "pitch_rad", "yaw_rad"]
    s = section.solutions
    tension = (tension_at_winch(s[..., 0], s[..., 1], s[..., 2], w) if len(s)
               else np.empty((0, robot.n_cables)))
    lines = [",".join(header)]
    for k in range(len(section.x)):
        row = [f"{section.x[k]:.6f}", f"{section.y[k]:.6f}", "in" if section.inside[k] else "out",
               str(section.condition[k]), "|".join(section.violated[k])]
        values = [s[k, :, 0], s[k, :, 1], s[k, :, 2], tension[k]] + ([] if orientation is None else [orientation[k]])
        if section.own_solution[k]:
            row += [f"{v:.9g}" for v in np.concatenate(values)]
        else:
            row += [""] * sum(len(v) for v in values)
        lines.append(",".join(row))
    path = Path(path)
    path.write_text("\n".join(lines) + "\n")
    return path


def _path_panels(result) -> list[tuple[str, np.ndarray]]:
    """(label, values per pose) of a path check's margins, in the figure's order."""
    m = result.margins
    panels = [("tension margin [N]", m["tension"]), ("ground clearance [m]", m["ground_clearance"].min(axis=1)),
              ("condition number", m["condition_number"]),
              ("distance to border along the path [m]", m["distance_to_border"])]
    if "min_tension" in m:
        panels.insert(1, ("min tension margin [N]", m["min_tension"]))
    if "rest_length" in m:
        panels.insert(-2, ("rest-length margin [m]", m["rest_length"].min(axis=1)))
    if "cable_clearance" in m:
        panels.insert(-2, ("cable clearance [m]", m["cable_clearance"]))
    if "smallest_stiffness" in m:
        panels.insert(-2, ("smallest stiffness\neigenvalue [N/m]", m["smallest_stiffness"]))
    return panels


def _arc(positions: np.ndarray) -> np.ndarray:
    return np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(positions, axis=0), axis=1))]


def plot_path(result, robot: Robot, path: str | Path, *, substeps=None, dpi: int = 90) -> Path:
    """Write a figure of a path check's margins along the arc length [m]: tension
    margin [N], ground clearance [m] (lowest cable), with their conditions the
    min-tension, rest-length and cable clearance margins and the smallest
    stiffness eigenvalue [N/m], the condition number, the distance to the border
    along the path [m]; the first violation marked.  ``substeps``: the
    same check at its sub-step poses (:func:`.path.check_substeps`), drawn as the
    line between the waypoints' markers.  Returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    arc = _arc(result.positions)
    panels = _path_panels(result)
    dense = _path_panels(substeps) if substeps is not None else None
    fig, axes = plt.subplots(len(panels), 1, sharex=True, figsize=(6.4, 1.8 * len(panels)))
    for i, (ax, (label, values)) in enumerate(zip(axes, panels)):
        if dense is not None:
            ax.plot(_arc(substeps.positions), dense[i][1], "-", color="tab:green", linewidth=1,
                    label="sub-steps")
            ax.plot(arc, values, "o", color="tab:blue", markersize=3, label="waypoints")
        else:
            ax.plot(arc, values, ".-", color="tab:green", markersize=3)
        ax.set_ylabel(label, fontsize=8)
        if label.startswith("condition"):
            ax.set_yscale("log")
        elif not label.startswith("distance"):
            ax.axhline(0.0, color="black", linewidth=0.8)
        elif not np.any(np.isfinite(values)):  # (an empty panel would say nothing)
            ax.text(0.5, 0.5, "the path does not leave the workspace after any waypoint", transform=ax.transAxes,
                    ha="center", va="center", fontsize=8)
        first = result.first_violation
        if first is not None:
            ax.axvline(first.arc_length, color="tab:red", linestyle="--", linewidth=1)
    if dense is not None:
        axes[0].legend(fontsize=7, loc="best")
    axes[-1].set_xlabel("arc length from the first waypoint [m]")
    first = result.first_violation
    title = f"{robot.name}: path of {len(arc)} waypoints, " + (
        "reachable" if first is None else f"first violation: {first.condition} at {first.arc_length:.3f} m")
    axes[0].set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return Path(path)


def plot_atlas(result, path: str | Path, *, dpi: int = 90) -> Path:
    """Write a figure of an atlas: area against altitude for each orientation (and
    the total-orientation intersection and union), a stacked 3D view of the
    first orientation's levels, their border poses coloured by condition, and with
    several orientations the intersection and union at the middle level."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    zs = result.altitudes
    inter, union = result.total_orientation()
    several = len(result.request.orientations) > 1
    fig = plt.figure(figsize=(16 if several else 11, 5))
    panels = 3 if several else 2
    ax = fig.add_subplot(1, panels, 1)
    for k, rpy in enumerate(result.request.orientations):
        ax.plot(zs, [lv.area for lv in result.levels[k]], ".-", label=f"rpy {tuple(round(v, 3) for v in rpy)}")
    if len(result.request.orientations) > 1:
        ax.plot(zs, [s.area for s in inter], "k--", label="every orientation (intersection)")
        ax.plot(zs, [s.area for s in union], "k:", label="some orientation (union)")
    ax.set_xlabel("altitude of G [m]")
    ax.set_ylabel("area of the cross-section [m²]")
    ax.legend(fontsize=7)
    ax3 = fig.add_subplot(1, panels, 2, projection="3d")
    colours = {c.name: c.colour for c in cond.TABLE}
    for lv in result.levels[0]:
        if lv.border_x.size == 0:
            continue
        out = ~lv.border_inside
        for name in np.unique(lv.border_condition[out]):
            pick = out & (lv.border_condition == name)
            ax3.scatter(lv.border_x[pick], lv.border_y[pick], lv.z, s=0.3, c=colours.get(str(name), "grey"))
    ax3.set_xlabel("x [m]")
    ax3.set_ylabel("y [m]")
    ax3.set_zlabel("z [m]")
    if several:  # the total-orientation and union workspaces at the middle level
        a = len(zs) // 2
        ax2 = fig.add_subplot(1, panels, 3)
        for shape, colour, label in ((union[a], "tab:blue", "some orientation (union)"),
                                     (inter[a], "tab:green", "every orientation (intersection)")):
            for n, part in enumerate(getattr(shape, "geoms", [shape]) if not shape.is_empty else []):
                x, y = part.exterior.xy
                ax2.fill(x, y, color=colour, alpha=0.4, label=label if n == 0 else None)
        ax2.set_aspect("equal")
        ax2.set_xlabel("x [m]")
        ax2.set_ylabel("y [m]")
        ax2.set_title(f"z = {zs[a]:g} m", fontsize=9)
        ax2.legend(fontsize=7)
    fig.suptitle(f"{result.robot.name}: workspace atlas, {len(zs)} altitudes x "
                 f"{len(result.request.orientations)} orientations, alpha = {result.request.alpha * 100:g} cm")
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return Path(path)
