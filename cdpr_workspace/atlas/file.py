"""The atlas file: HDF5 (h5py), one file, format documented in docs/atlas_format.md.

HDF5 rather than Zarr: an atlas is one artefact a designer mails, archives or
opens in MATLAB, HDFView or C; a Zarr store is a directory of many small files
(or a zip of them), which suits cloud object stores and parallel writers, neither
of which an atlas needs (it is written once, by one process, at the end).

Written to ``<path>.part`` and renamed when complete, so a file under the final
name is never half-written.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..model.config_file import short

FORMAT = "cdpr_workspace.atlas"
FORMAT_VERSION = 1


class AtlasFileError(InputError):
    """A file that is not an atlas this version can read; the message says why."""


def _rings(shape):
    """(vertices (m, 2), offsets (r + 1,), polygon index (r,), is_hole (r,)) of a
    shapely (Multi)Polygon: ring j is vertices[offsets[j]:offsets[j + 1]] (closed:
    the last vertex repeats the first)."""
    vertices, offsets, owner, hole = [], [0], [], []
    parts = [] if shape.is_empty else list(getattr(shape, "geoms", [shape]))
    for p, part in enumerate(parts):
        for ring, is_hole in [(part.exterior, False)] + [(r, True) for r in part.interiors]:
            xy = np.asarray(ring.coords, dtype=float)[:, :2]
            vertices.append(xy)
            offsets.append(offsets[-1] + len(xy))
            owner.append(p)
            hole.append(is_hole)
    v = np.concatenate(vertices) if vertices else np.zeros((0, 2))
    return v, np.array(offsets, dtype=np.int64), np.array(owner, dtype=np.int64), np.array(hole, dtype=bool)


def shape_of(vertices, offsets, owner, hole):
    """The shapely geometry of :func:`_rings`'s arrays."""
    from shapely.geometry import MultiPolygon, Polygon

    polygons: dict[int, list] = {}
    for j in range(len(owner)):
        ring = vertices[offsets[j]:offsets[j + 1]]
        polygons.setdefault(int(owner[j]), [None, []])
        if hole[j]:
            polygons[int(owner[j])][1].append(ring)
        else:
            polygons[int(owner[j])][0] = ring
    parts = [Polygon(shell, holes) for shell, holes in polygons.values() if shell is not None]
    return MultiPolygon(parts) if parts else Polygon()


def _write_shape(group, shape) -> None:
    v, o, p, h = _rings(shape)
    group.create_dataset("ring_vertices", data=v)
    group.create_dataset("ring_offsets", data=o)
    group.create_dataset("ring_polygon", data=p)
    group.create_dataset("ring_is_hole", data=h)


def _json(value) -> str:
    return json.dumps(value, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o))


def write_atlas(result, path: str | Path) -> Path:
    """Write an :class:`atlas.Atlas`; returns the path."""
    import h5py

    path = Path(path)
    part = path.with_name(path.name + ".part")
    robot, request = result.robot, result.request
    robot_text = Path(robot.source).read_text(encoding="utf-8") if robot.source and Path(robot.source).is_file() \
        else ""
    summary = result.summary()
    inter, union = result.total_orientation()
    try:
        with h5py.File(part, "w") as f:
            f.attrs["format"] = FORMAT
            f.attrs["format_version"] = FORMAT_VERSION
            f.attrs["units"] = "SI: m, N, rad"
            f.attrs["robot_name"] = robot.name
            f.attrs["robot_file"] = robot_text
            f.attrs["robot_sha256"] = hashlib.sha256(robot_text.encode()).hexdigest()
            f.attrs["request"] = _json({
                "z_min": request.z_min, "z_max": request.z_max, "dz": request.dz, "alpha": request.alpha,
                "orientations": [list(r) for r in request.orientations],
                "conditions": [c if isinstance(c, str) else getattr(c, "name", str(c)) for c in request.conditions],
                "limits": {k: getattr(request.limits, k) for k in ("max_tension", "min_tension", "min_rest_length",
                                                                    "max_rest_length", "ground_altitude")},
                "polygon_tolerance": request.polygon_tolerance, "scan_spacing": request.spacing,
                "region": request.region, "max_poses": request.max_poses, "refine": request.refine})
            f.attrs["summary"] = _json(summary)
            f.create_dataset("altitudes", data=result.altitudes)
            f.create_dataset("orientations", data=np.array(request.orientations, dtype=float))
            f.create_dataset("volume", data=np.array(summary["volume"], dtype=float))
            levels = f.create_group("levels")
            for k, row in enumerate(result.levels):
                for a, level in enumerate(row):
                    g = levels.create_group(f"o{k:03d}_z{a:04d}")
                    g.attrs["z"] = level.z
                    g.attrs["rpy"] = np.array(level.rpy)
                    g.attrs["orientation_index"] = k
                    g.attrs["altitude_index"] = a
                    g.attrs["area"] = level.area
                    g.attrs["components"] = level.components
                    g.attrs["perimeter"] = _json(level.perimeter)
                    g.attrs["sections"] = level.sections
                    g.attrs["truncated"] = level.truncated
                    g.attrs["seconds"] = level.seconds
                    _write_shape(g, level.polygon)
                    g.create_dataset("border_xy", data=np.c_[level.border_x, level.border_y].reshape(-1, 2))
                    g.create_dataset("border_inside", data=level.border_inside.astype(bool))
                    g.create_dataset("border_condition", data=np.array([str(c) for c in level.border_condition],
                                                                       dtype=h5py.string_dtype()))
                    g.create_dataset("max_tension_at_winch", data=level.max_tension_at_winch)
                    g.create_dataset("max_rest_length", data=level.max_rest_length)
            total = f.create_group("total_orientation")
            for name, shapes in (("intersection", inter), ("union", union)):
                group = total.create_group(name)
                for a, shape in enumerate(shapes):
                    g = group.create_group(f"z{a:04d}")
                    g.attrs["z"] = float(result.altitudes[a])
                    g.attrs["area"] = float(shape.area)
                    _write_shape(g, shape)
        os.replace(part, path)
    except BaseException:
        part.unlink(missing_ok=True)
        raise
    return path


def read_levels(path: str | Path) -> dict:
    """{"altitudes", "orientations", "levels": {(k, a): {"z", "rpy", "shape", "area", ...}}, "attrs"} with h5py."""
    import h5py

    try:
        f = h5py.File(path, "r")
    except (OSError, FileNotFoundError) as error:
        raise AtlasFileError(f"{path}: not readable as HDF5 ({error})") from None
    with f:
        if f.attrs.get("format") != FORMAT:
            raise AtlasFileError(f"{path}: not a {FORMAT} file")
        version = int(f.attrs.get("format_version", -1))
        if version != FORMAT_VERSION:
            raise AtlasFileError(f"{path}: format version {version}, this reader takes {FORMAT_VERSION}")
        try:
            out = _levels_of(f)
        except (KeyError, ValueError, TypeError, IndexError, AttributeError, OSError) as error:
            raise AtlasFileError(f"{path}: a damaged {FORMAT} file ({type(error).__name__}: "
                                 f"{short(str(error))})") from None
    if not (np.all(np.isfinite(out["altitudes"])) and np.all(np.isfinite(out["orientations"]))):
        raise AtlasFileError(f"{path}: a damaged {FORMAT} file (altitudes or orientations not finite)")
    if len(out["altitudes"]) == 0 or len(out["orientations"]) == 0:
        raise AtlasFileError(f"{path}: an atlas file with no level")
    missing = [(k, a) for k in range(len(out["orientations"])) for a in range(len(out["altitudes"]))
               if (k, a) not in out["levels"]]
    if missing:
        raise AtlasFileError(f"{path}: a damaged {FORMAT} file (level {missing[0]} missing)")
    return out


def _levels_of(f) -> dict:
    out = {"altitudes": np.asarray(f["altitudes"][()], dtype=float),
           "orientations": np.asarray(f["orientations"][()], dtype=float).reshape(-1, 3), "levels": {},
           "attrs": {k: f.attrs[k] for k in f.attrs}}
    for name, g in f["levels"].items():
        key = (int(g.attrs["orientation_index"]), int(g.attrs["altitude_index"]))
        out["levels"][key] = {
            "z": float(g.attrs["z"]), "rpy": g.attrs["rpy"][()].tolist(), "area": float(g.attrs["area"]),
            "shape": shape_of(g["ring_vertices"][()], g["ring_offsets"][()], g["ring_polygon"][()],
                              g["ring_is_hole"][()]),
        }
    return out


#: Orientation reach of an atlas of one orientation [rad]: a query must have it.
SINGLE_ORIENTATION_REACH = 1e-6


def _nearest(data: dict, z: float, rpy) -> tuple[int, int, float, float]:
    """(orientation index, altitude index, |dz| [m], rotation angle [rad]) of the
    computed level nearest to (z, rpy)."""
    from scipy.spatial.transform import Rotation

    zs, rpys = data["altitudes"], data["orientations"]
    a = int(np.argmin(np.abs(zs - z)))
    target = Rotation.from_euler("xyz", rpy)
    angles = [(Rotation.from_euler("xyz", r).inv() * target).magnitude() for r in rpys]
    k = int(np.argmin(angles))
    return k, a, float(abs(zs[a] - z)), float(angles[k])


def _reach(data: dict) -> tuple[float, float]:
    """How far from a computed level a query is still answered by it: half the
    altitude step [m] and half the smallest angle between two orientations
    [rad] (one orientation: SINGLE_ORIENTATION_REACH)."""
    from scipy.spatial.transform import Rotation

    zs, rpys = data["altitudes"], data["orientations"]
    try:
        dz = float(json.loads(data["attrs"]["request"])["dz"])
    except (KeyError, TypeError, ValueError):
        dz = float(np.min(np.diff(zs))) if len(zs) > 1 else 0.0
    rotations = [Rotation.from_euler("xyz", r) for r in rpys]
    gaps = [(p.inv() * q).magnitude() for i, p in enumerate(rotations) for q in rotations[i + 1:]]
    return dz / 2 * (1 + 1e-9), (min(gaps) / 2 if gaps else SINGLE_ORIENTATION_REACH)


def _out_of_range(data: dict, dz: float, angle: float) -> str | None:
    """Why a query at (|dz|, angle) from its nearest level is beyond the atlas, or None."""
    z_reach, angle_reach = _reach(data)
    if dz > z_reach:
        zs = data["altitudes"]
        return (f"altitude {dz:g} m from the nearest level, beyond the atlas's z {zs.min():g} to {zs.max():g} m "
                f"(half a level step: {z_reach:g} m)")
    if angle > angle_reach:
        return (f"orientation {angle:g} rad from the nearest computed one, more than {angle_reach:g} rad "
                "(half the smallest step between the atlas's orientations)")
    return None


def query_section(path: str | Path, z: float, rpy=(0.0, 0.0, 0.0)) -> dict:
    """The cross-section of the nearest computed level: its polygons (outer ring
    and holes of each component, [x, y] in m), area, components, distances."""
    data = read_levels(path)
    k, a, dz, angle = _nearest(data, z, rpy)
    level = data["levels"][(k, a)]
    why = _out_of_range(data, dz, angle)
    shape = level["shape"]
    parts = [] if shape.is_empty or why else list(getattr(shape, "geoms", [shape]))
    return {"z": float(z), "rpy": [float(v) for v in rpy], "in_range": why is None, "out_of_range": why,
            "level": {"z": level["z"], "rpy": level["rpy"], "area": level["area"]},
            "altitude_distance": dz, "orientation_distance": angle,
            "polygons": [{"outer": np.asarray(p.exterior.coords)[:, :2].tolist(),
                          "holes": [np.asarray(h.coords)[:, :2].tolist() for h in p.interiors]} for p in parts]}


def query(path: str | Path, position, rpy=(0.0, 0.0, 0.0)) -> dict:
    """Is the pose inside the atlas's nearest level?  Nothing is interpolated: the
    nearest computed altitude and orientation answer, with their distances."""
    from shapely.geometry import Point

    data = read_levels(path)
    k, a, dz, angle = _nearest(data, position[2], rpy)
    level = data["levels"][(k, a)]
    why = _out_of_range(data, dz, angle)
    shape = level["shape"]
    point = Point(position[0], position[1])
    inside = why is None and bool(shape.covers(point))
    distance = float(shape.boundary.distance(point)) if not shape.is_empty and why is None else math.inf
    return {"position": [float(v) for v in position], "rpy": [float(v) for v in rpy], "inside": inside,
            "in_range": why is None, "out_of_range": why,
            "level": {"z": level["z"], "rpy": level["rpy"], "area": level["area"]},
            "altitude_distance": dz, "orientation_distance": angle,
            "distance_to_border": distance if math.isfinite(distance) else None}
