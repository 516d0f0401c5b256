"""The certified cells of the paper's case 3 (MARIONET-CRANE, z = 2 m, tension and
ground) at 5 cm against the bisection depth (certify.cells.certify_section_cells,
adaptive, on WORKERS processes, default 2): the certified fraction of the
approximate area, the undecided area, the cells tested and the time; per level
of the default depth, the cells tested and the leaves by status; and where the
undecided band lies: the distance of its cells to the approximate border and
their slack scale (docs/method.md, section 7).  With --figure FILE.png, the
section with its cells at the deepest depth; with --band-figure FILE.png, where
the undecided band lies: a stretch of the border with its cells, and each
leaf's half-width and slack scale against its distance to the border.
Run: .venv/bin/python bench/bench_certify_cells.py [--alpha 0.05] [--depths 1,2,3]
     [--figure FILE.png] [--band-figure FILE.png]
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from bench_ik import machine  # noqa: E402
from cdpr_workspace import load_robot  # noqa: E402
from cdpr_workspace.certify.bounds import UNDECIDED  # noqa: E402
from cdpr_workspace.certify.cells import border_region, certify_section_cells, default_depth  # noqa: E402
from cdpr_workspace.section.border import SectionRequest, cross_section  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def band(section, cells) -> str:
    """Percentiles of the undecided cells' distance to the approximate border
    (inside it) and of the failed ones' slack scale."""
    import shapely

    region = border_region(section)
    undecided = [leaf for leaf in cells.leaves if leaf.status == UNDECIDED]
    inside = [leaf for leaf in undecided if region.contains(shapely.Point(leaf.x, leaf.y))]
    distance = np.array([region.exterior.distance(shapely.Point(leaf.x, leaf.y)) for leaf in inside])
    scale = np.array([leaf.certificate.slack_scale for leaf in inside if leaf.certificate is not None
                      and np.isfinite(leaf.certificate.slack_scale)])
    area = sum((2 * leaf.half_width) ** 2 for leaf in inside)
    text = (f"undecided inside the border: {len(inside)} cells, {area:.3f} m^2; distance to the border "
            f"p50 {np.median(distance):.3f} m, p90 {np.percentile(distance, 90):.3f} m, "
            f"max {distance.max():.3f} m")
    if len(scale):
        text += f"; slack scale of the failed ones p50 {np.median(scale):.4f} m, p90 {np.percentile(scale, 90):.4f} m"
    return text


def band_figure(section, cells, path, window=((0.9, 1.7), (10.6, 11.5))) -> None:
    """Where the undecided band lies (docs/figures/certified_band.png): (a) the
    cells over a stretch of the border (``window`` [m]); (b) each leaf inside
    the border, half-width against distance to the border, by status; (c) the
    slack scale of the leaves whose certificate has one, against the same
    distance, by status, with the R at which the smallest cells certify (their
    half-width is 2 to 8 % of R)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import shapely
    from matplotlib.patches import Rectangle

    from cdpr_workspace.certify.bounds import IN, OUT

    region = border_region(section)
    colour = {IN: "#009E73", OUT: "#555555", UNDECIDED: "#E69F00"}  # colour-blind safe (Okabe-Ito)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.8))
    (x0, x1), (y0, y1) = window
    for leaf in cells.leaves:
        if x0 <= leaf.x <= x1 and y0 <= leaf.y <= y1:
            h = leaf.half_width
            axes[0].add_patch(Rectangle((leaf.x - h, leaf.y - h), 2 * h, 2 * h, facecolor=colour[leaf.status],
                                        edgecolor="white", linewidth=0.2))
    for chain in section.polygons.chains:
        v = np.asarray(chain.vertices)
        axes[0].plot(v[:, 0], v[:, 1], color="black", linewidth=1.0)
    axes[0].set(xlim=window[0], ylim=window[1], aspect="equal", xlabel="x [m]", ylabel="y [m]",
                title="(a) cells near the border (green in, grey out, orange undecided)")
    inside = [leaf for leaf in cells.leaves if region.contains(shapely.Point(leaf.x, leaf.y))]
    distance = np.array([region.exterior.distance(shapely.Point(leaf.x, leaf.y)) for leaf in inside])
    for status in (IN, UNDECIDED):
        pick = [n for n, leaf in enumerate(inside) if leaf.status == status]
        axes[1].scatter(distance[pick], [1e3 * inside[n].half_width for n in pick], s=4, color=colour[status],
                        label=f"{status} ({len(pick)} leaves)", alpha=0.5)
    axes[1].set(xscale="log", yscale="log", xlabel="distance to the border [m]", ylabel="leaf half-width [mm]",
                title="(b) the leaves' size against the border's distance")
    axes[1].legend(loc="upper left")
    floor = section.alpha / 2 ** (cells.summary.depth + 1)
    for status in (IN, UNDECIDED):
        pick = [n for n, leaf in enumerate(inside) if leaf.status == status and leaf.certificate is not None
                and np.isfinite(leaf.certificate.slack_scale)]
        axes[2].scatter(distance[pick], [inside[n].certificate.slack_scale for n in pick], s=4, color=colour[status],
                        alpha=0.4, label=f"{status} leaves")
    axes[2].axhspan(floor / 0.08, floor / 0.02, color="#BBBBBB", alpha=0.4,
                    label=f"R at which {1e3 * floor:g} mm half-widths certify (2 to 8 % of R)")
    axes[2].set(xscale="log", yscale="log", xlabel="distance to the border [m]", ylabel="R [m]",
                title="(c) the slack scale R = min over cables of fx / |grad fx|", xlim=(1e-3, 1.0))
    axes[2].legend(loc="upper left")
    fig.suptitle(f"MARIONET-CRANE, case 3 at {100 * section.alpha:g} cm: certified in {cells.summary.certified_area:.2f} m^2, undecided "
                 f"{cells.summary.undecided_area:.2f} m^2 (cells down to {1e3 * 2 * floor:g} mm)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--alpha", type=float, default=0.05, help="grid step [m] (default 0.05)")
    parser.add_argument("--depths", default="1,2,3", help="bisection depths, comma-separated")
    parser.add_argument("--figure", help="write the section with its cells at the deepest depth")
    parser.add_argument("--band-figure", help="write where the undecided band lies (deepest depth)")
    args = parser.parse_args()
    workers = int(os.environ.get("WORKERS", "2"))
    robot = load_robot(ROOT / "config" / "marionet_crane.yaml")
    print(f"machine: {machine()}; {workers} workers")
    section = cross_section(robot, SectionRequest(altitude=2.0, alpha=args.alpha, start=(3.0, 8.0),
                                                  conditions=("tension", "ground")))
    approximate = section.polygons.area
    print(f"case 3 at {100 * args.alpha:g} cm: approximate area {approximate:.3f} m^2; default depth "
          f"{default_depth(args.alpha)}")
    print(f"{'depth':>5} {'cell_mm':>7} {'certified':>9} {'fraction':>8} {'undecided':>9} {'tested':>7} {'seconds':>7}")
    runs = {}
    for depth in (int(d) for d in args.depths.split(",")):
        cells = runs[depth] = certify_section_cells(robot, section, depth=depth, workers=workers)
        s = cells.summary
        print(f"{depth:>5} {1e3 * section.alpha / 2 ** depth:>7.2f} {s.certified_area:>9.3f} "
              f"{s.certified_area / approximate:>8.1%} {s.undecided_area:>9.3f} {s.cells_tested:>7} {s.seconds:>7.1f}")
    deepest = runs[max(runs)]
    s = deepest.summary
    print(f"depth {s.depth}: {s.steps_certified} of {s.steps} steps of one branch, {s.components} component(s), "
          f"largest {s.largest_component_area:.3f} m^2, anchored {s.anchored_area:.3f} m^2")
    for level in s.levels:
        print(f"  depth {level['depth']} (half-width {1e3 * level['half_width']:g} mm): {level['tested']} tested; "
              f"leaves {level['in']} in, {level['out']} out, {level['undecided']} undecided")
    print(band(section, deepest))
    if args.figure:
        from cdpr_workspace.report.plotting import plot_section

        plot_section(section, robot, args.figure, cells=deepest)
        print(f"figure: {args.figure}")
    if args.band_figure:
        band_figure(section, deepest, args.band_figure)
        print(f"figure: {args.band_figure}")


if __name__ == "__main__":
    main()
