"""Robot model and its configuration file.

A robot is immutable and in SI units once loaded; :func:`load_robot` is the only
place where a file's declared length unit is converted and where every field is
validated.  Each problem raises :class:`ConfigError` naming the field, the value
and what was expected.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .config_file import ConfigError, check_keys, parse_yaml, read_text, short
from .pose import MAX_COORDINATE

#: The six-cable robots every part of the product handles; redundant robots
#: (up to MAX_CABLES) go through the tension distribution, under-constrained
#: ones (from MIN_CABLES) have free angles (docs/method.md, section 11).
N_CABLES = 6
MIN_CABLES, MAX_CABLES = 3, 12
#: The free angles (indices into (roll, pitch, yaw)) of an under-constrained
#: robot of n cables: what equilibrium decides, the other coordinates imposed.
FREE_ANGLES = {3: (0, 1, 2), 4: (0, 1), 5: (0,)}
GRAVITY = 9.81  # m/s^2

LENGTH_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}

_PACKAGE_DIR = Path(__file__).resolve().parents[1]  # cdpr_workspace/


#: Keys of a robot file, per mapping.
KEYS = {
    "": ("name", "length_unit", "winches", "attachments", "cable", "platform", "ground_altitude", "gravity",
         "cross_section", "escape_bound", "cables", "clearance", "obstacles"),
    "cable": ("young_modulus", "diameter", "linear_density", "max_tension"),
    #: One entry per cable (optional), each key overriding the cable block's.
    "cables": ("young_modulus", "diameter", "linear_density", "max_tension"),
    "platform": ("mass", "body"),
    #: The platform's body (platform frame): a box or the hull of points.
    "body": ("box", "points"),
    "cross_section": ("altitude", "rpy", "start"),
    "escape_bound": ("rest_length_ratio", "fx_fraction"),
    #: One entry per obstacle, with one of the two shapes.
    "obstacles": ("name", "box", "cylinder"),
    "box": ("min", "max"),
    "cylinder": ("center", "radius", "z"),
}
#: Most obstacles a robot file may list (each is checked against every cable
#: at every solved pose of a section with the interference condition).
MAX_OBSTACLES = 64
#: The escape bound's defaults (docs/method.md, section 4): a solution with a
#: rest length above REST_LENGTH_RATIO times its cable's chord, or an fx below
#: FX_FRACTION times the platform weight, has escaped (no solution of the
#: workspace).  inf / 0 switch the criteria off.
ESCAPE_REST_RATIO = 10.0
ESCAPE_FX_FRACTION = 1e-6
#: Ranges of physical data that can be a cable robot (SI units): outside them a
#: file is refused rather than computed into "0 solutions".
RANGES = {
    "cable.young_modulus (Pa)": (1e6, 1e13),
    "cable.diameter (m)": (1e-5, 1.0),
    "cable.linear_density (kg/m)": (1e-6, 1e3),
    "cable.max_tension (N)": (1e-3, 1e9),
    "platform.mass (kg)": (1e-3, 1e7),
    "gravity (m/s^2)": (0.1, 100.0),
}
#: Smallest singular value of the straight-cable wrench matrix, relative to the
#: largest, for the platform to be held in all six directions.
MIN_WRENCH_RANK_RATIO = 1e-9


def share_file(*parts: str) -> Path:
    """A data file of this package (``config/...``, ``launch/...``).

    From a source checkout (also an editable install) the checkout's own file, so
    that an edited robot file is what runs; installed (colcon, wheels) the copy in
    the package's share directory, found through the ament index when
    ament_index_python is there, else under ``sys.prefix/share``.
    """
    checkout = _PACKAGE_DIR.parent
    if (checkout / "package.xml").is_file() and (checkout / parts[0]).is_dir():
        return checkout.joinpath(*parts)
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    except ImportError:  # the core runs without any ROS package
        pass
    else:
        try:
            return Path(get_package_share_directory("cdpr_workspace")).joinpath(*parts)
        except PackageNotFoundError:
            pass
    return Path(sys.prefix, "share", "cdpr_workspace").joinpath(*parts)


def default_robot_path() -> Path:
    """Path of the built-in robot file (MARIONET-CRANE)."""
    return share_file("config", "marionet_crane.yaml")


@dataclass(frozen=True)
class Obstacle:
    """A fixed obstacle the cables keep their clearance from (the interference
    condition, docs/method.md section 12), SI units: a ``box`` (axis-aligned;
    ``numbers`` = x_min, y_min, z_min, x_max, y_max, z_max) or a vertical
    ``cylinder`` (``numbers`` = centre x, centre y, radius, z_min, z_max, 0)."""

    name: str
    shape: str
    numbers: tuple[float, float, float, float, float, float]

    def describe(self) -> str:
        n = self.numbers
        if self.shape == "box":
            return (f"box x {n[0]:g}..{n[3]:g} m, y {n[1]:g}..{n[4]:g} m, z {n[2]:g}..{n[5]:g} m")
        return f"cylinder at ({n[0]:g}, {n[1]:g}) m, radius {n[2]:g} m, z {n[3]:g}..{n[4]:g} m"


@dataclass(frozen=True)
class Body:
    """The platform's body, a convex polytope in the platform frame [m]: its
    faces' ``planes`` (F, 4), each (n, h) with n the outward unit normal, the
    body being n . x <= h; its ``vertices`` (V, 3); ``given``: "box",
    "points" or "attachments" (the default, the hull of the attachment points)."""

    planes: np.ndarray
    vertices: np.ndarray
    given: str

    @property
    def size(self) -> float:
        """Largest distance between two of its vertices [m] (the departure's scale)."""
        d = self.vertices[:, None, :] - self.vertices[None, :, :]
        return float(np.sqrt((d * d).sum(axis=2)).max())

    def faces_at(self, point: np.ndarray) -> list[int]:
        """The faces through ``point`` (platform frame [m], within ON_SURFACE)."""
        return _faces_at(self.planes, point)


#: How the interference margin names the platform's body (no obstacle may
#: take the name).
PLATFORM_BODY = "platform body"
#: Most faces a body may have (each cable's faces at its attachment point are
#: a bit mask of a float in the kernels' table).
MAX_BODY_FACES = 48


#: Keys of Robot.derived kept per robot.
DERIVED_KEYS = 64
_MISSING = object()


@dataclass(frozen=True)
class Robot:
    """A robot of n cables (MIN_CABLES to MAX_CABLES) with sagging cables, SI units.

    ``winches``: (n, 3) winch points A_i, world frame [m].
    ``attachments``: (n, 3) attachment points b_i, platform frame [m].
    """

    name: str
    winches: np.ndarray
    attachments: np.ndarray
    young_modulus: float  # Pa
    diameter: float  # m
    linear_density: float  # kg/m
    max_tension: float  # N
    platform_mass: float  # kg
    ground_altitude: float  # m
    section_altitude: float  # m
    section_rpy: tuple[float, float, float]  # rad
    start_xy: tuple[float, float]  # m
    gravity: float = GRAVITY  # m/s^2
    #: The escape bound (ESCAPE_REST_RATIO): inf and 0 switch its criteria off.
    escape_rest_ratio: float = ESCAPE_REST_RATIO
    escape_fx_fraction: float = ESCAPE_FX_FRACTION
    source: str = ""
    #: Per-cable (n, 4) young_modulus [Pa], diameter [m], linear_density
    #: [kg/m] and max_tension [N] when the file's ``cables`` gives them (a
    #: cable the list does not change keeps the cable block's); None: every
    #: cable is the cable block's.
    per_cable: np.ndarray | None = None
    #: Whether the file gave a cross_section (else altitude 0 and start (0, 0)
    #: are placeholders, which a section must not use silently).
    has_section: bool = True
    #: The interference condition's clearance between two cables beyond their
    #: radii [m] (docs/method.md, section 12).
    clearance: float = 0.0
    #: Fixed obstacles (buildings, masts) every cable keeps its radius plus
    #: ``clearance`` from, in the interference condition.
    obstacles: tuple[Obstacle, ...] = ()
    #: The platform's body, which every cable leaves outwards at its attachment
    #: point (docs/method.md, section 12); None: no body (a flat or absent one).
    body: Body | None = None

    def __post_init__(self) -> None:
        for name in ("winches", "attachments", "per_cable"):
            if getattr(self, name) is None:
                continue
            array = np.array(getattr(self, name), dtype=float)
            array.setflags(write=False)
            object.__setattr__(self, name, array)

    def with_escape_bound(self, rest_length_ratio: float, field: str = "escape_bound") -> "Robot":
        """This robot with the escape bound's rest-length ratio replaced; inf
        switches the bound off (both criteria).  ConfigError naming ``field``."""
        ratio = _escape_ratio(rest_length_ratio, field)
        fraction = 0.0 if math.isinf(ratio) else self.escape_fx_fraction
        return dataclasses.replace(self, escape_rest_ratio=ratio, escape_fx_fraction=fraction)

    @property
    def escape_bound_text(self) -> str:
        """The bound in words, for messages."""
        if math.isinf(self.escape_rest_ratio) and self.escape_fx_fraction == 0.0:
            return "no escape bound"
        return (f"a rest length above {self.escape_rest_ratio:g} times its chord, or fx below "
                f"{self.escape_fx_fraction:g} times the platform weight")

    @property
    def n_cables(self) -> int:
        """Number of cables n."""
        return int(self.winches.shape[0])

    @property
    def free_angles(self) -> tuple[int, ...]:
        """The angles (indices into (roll, pitch, yaw)) equilibrium decides: none
        from six cables on (FREE_ANGLES)."""
        return FREE_ANGLES.get(self.n_cables, ())

    @property
    def redundant(self) -> bool:
        """More cables than the platform's six degrees of freedom: the solutions
        of a pose form a family (the tension distribution)."""
        return self.n_cables > 6

    @property
    def cable_area(self) -> float:
        """Cross-section area A0 of a cable of the cable block [m^2] (its
        properties: per cable, cable_weights and stiffnesses)."""
        return math.pi * self.diameter**2 / 4.0

    @property
    def stiffness(self) -> float:
        """Axial stiffness EA = E A0 [N]."""
        return self.young_modulus * self.cable_area

    @property
    def cable_weight(self) -> float:
        """Weight per unit unstrained length w = mu g [N/m]."""
        return self.linear_density * self.gravity

    @property
    def uniform_cables(self) -> bool:
        """Every cable of the cable block's properties (no per-cable ones)."""
        return self.per_cable is None

    def _per_cable(self, k: int, uniform: float) -> np.ndarray:
        if self.per_cable is None:
            return np.full(self.n_cables, float(uniform))
        return self.per_cable[:, k].copy()

    @property
    def cable_weights(self) -> np.ndarray:
        """(n,) weight per unit unstrained length of each cable w_i = mu_i g [N/m]:
        what every formula and kernel takes (cable_weight when uniform)."""
        return self._per_cable(2, self.linear_density) * self.gravity

    @property
    def stiffnesses(self) -> np.ndarray:
        """(n,) axial stiffness E_i A_i of each cable [N] (stiffness when uniform)."""
        if self.per_cable is None:
            return np.full(self.n_cables, self.stiffness)
        return self.per_cable[:, 0] * (math.pi * self.per_cable[:, 1] ** 2 / 4.0)

    @property
    def max_tensions(self) -> np.ndarray:
        """(n,) largest allowed tension of each cable [N] (max_tension when
        uniform): the tension condition's limits and the tension
        distribution's (docs/method.md, sections 1 and 11)."""
        return self._per_cable(3, self.max_tension)

    @property
    def diameters(self) -> np.ndarray:
        """(n,) diameter of each cable [m]."""
        return self._per_cable(1, self.diameter)

    def derived(self, key, make):
        """``make()``, computed once per robot and ``key`` and kept with the
        robot, which is immutable: what other modules derive from it (its kernel
        data, its limits vector, its distribution's sharpness per tension
        limits) lives as long as it does, and a robot made anew (an edited file)
        gets its own.  More than DERIVED_KEYS keys (a node asked for many
        distinct limits) start the store afresh."""
        store = self.__dict__.get("_derived")
        if store is None:
            store = {}
            object.__setattr__(self, "_derived", store)
        known = store.get(key, _MISSING)
        if known is _MISSING:
            if len(store) >= DERIVED_KEYS:
                store.clear()
            known = store[key] = make()
        return known

    @property
    def interference_pairs(self) -> tuple[np.ndarray, np.ndarray]:
        """The pairs of cables the interference condition checks, (m, 2) int64
        cable indices i < j, and their clearances (m,) [m]: the sum of the two
        radii plus ``clearance``.  Two cables attached at one platform point
        are not a pair: they meet there by design, and, each in its own
        vertical plane through that point, nowhere else unless the two planes
        coincide (docs/method.md, section 12).  (Two winches at one point are
        refused by the loader.)"""
        return self.derived("interference_pairs", self._interference_pairs)

    def _interference_pairs(self) -> tuple[np.ndarray, np.ndarray]:
        radii = self.diameters / 2.0
        pairs, clearances = [], []
        for i in range(self.n_cables):
            for j in range(i + 1, self.n_cables):
                if np.allclose(self.attachments[i], self.attachments[j], rtol=0.0, atol=1e-9):
                    continue
                pairs.append((i, j))
                clearances.append(radii[i] + radii[j] + self.clearance)
        made = (np.array(pairs, dtype=np.int64).reshape(-1, 2), np.array(clearances, dtype=float))
        for array in made:
            array.setflags(write=False)
        return made

    @property
    def obstacle_rows(self) -> np.ndarray:
        """The obstacle table of the interference kernels, (q n, 9): for each
        obstacle, then each cable i, (i, kind, its six numbers [m], cable i's
        radius plus ``clearance`` [m]); kind 1 for a box, 2 for a cylinder
        (interference.BOX, CYLINDER)."""
        return self.derived("obstacle_rows", self._obstacle_rows)

    def _obstacle_rows(self) -> np.ndarray:
        radii = self.diameters / 2.0
        rows = [(i, 1.0 if o.shape == "box" else 2.0, *o.numbers, radii[i] + self.clearance)
                for o in self.obstacles for i in range(self.n_cables)]
        made = np.array(rows, dtype=float).reshape(-1, 9)
        made.setflags(write=False)
        return made

    @property
    def body_table(self) -> np.ndarray:
        """The body's block of the interference kernels' table: [0] without a
        body; else F, its size [m], the indices a, b of two attachment points
        whose levers give the rotation back, the inverse (row-major) of the
        matrix [b_a, b_b, b_a x b_b] (columns), the F planes (n, h), then per
        cable the bit mask of the faces through its attachment point and its
        radius plus ``clearance`` [m]."""
        return self.derived("body_table", self._body_table)

    def _body_table(self) -> np.ndarray:
        if self.body is None:
            made = np.zeros(1)
        else:
            a, b = _lever_pair(self.attachments)
            basis = np.c_[self.attachments[a], self.attachments[b],
                          np.cross(self.attachments[a], self.attachments[b])]
            planes = self.body.planes
            masks = [sum(1 << f for f in _faces_at(planes, p)) for p in self.attachments]
            radii = self.diameters / 2.0 + self.clearance
            made = np.r_[float(len(planes)), self.body.size, float(a), float(b), np.linalg.inv(basis).ravel(),
                         planes.ravel(), np.c_[np.array(masks, dtype=float), radii].ravel()]
        made.setflags(write=False)
        return made

    @property
    def platform_weight(self) -> float:
        """m g [N]."""
        return self.platform_mass * self.gravity

    @property
    def platform_size(self) -> float:
        """Largest distance from G to an attachment point [m] (moment scale)."""
        return float(max(np.linalg.norm(self.attachments, axis=1).max(), 1e-3))


def _fail(field: str, value: Any, expected: str) -> None:
    raise ConfigError(f"{field}: got {short(value)}, expected {expected}")


def _number(data: dict, key: str, field: str, *, positive: bool = False, default=None) -> float:
    if key not in data:
        if default is not None:
            return float(default)
        _fail(field, None, "a number (field is missing)")
    value = data[key]
    if isinstance(value, str):
        # YAML 1.1 reads 100.0e9 (no sign in the exponent) as a string.
        try:
            value = float(value)
        except ValueError:
            _fail(field, value, "a number")
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        _fail(field, value, "a number")
    try:
        value = float(value)
    except OverflowError:  # an integer too large for a float
        _fail(field, value, "a finite number")
    if not math.isfinite(value):
        _fail(field, value, "a finite number")
    if positive and value <= 0.0:
        _fail(field, value, "a positive number")
    return value


def _escape_ratio(value, field: str) -> float:
    """A rest-length ratio of the escape bound: a number above 1, inf allowed."""
    if isinstance(value, str) and value.strip().lower() in (".inf", "inf", "+inf", "infinity"):
        value = math.inf
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        _fail(field, value, "a number above 1 (times the chord), or .inf for no bound")
    value = float(value)
    if not value > 1.0:  # NaN too
        _fail(field, value, "a number above 1 (times the chord), or .inf for no bound")
    return value


def _escape_bound(data: dict) -> tuple[float, float]:
    """(rest-length ratio, fx fraction) of the robot file's escape_bound."""
    bound = data.get("escape_bound", {})
    if not isinstance(bound, dict):
        _fail("escape_bound", bound, "a mapping with rest_length_ratio and fx_fraction")
    ratio = _escape_ratio(bound.get("rest_length_ratio", ESCAPE_REST_RATIO), "escape_bound.rest_length_ratio")
    fraction = _number(bound, "fx_fraction", "escape_bound.fx_fraction", default=ESCAPE_FX_FRACTION)
    if not 0.0 <= fraction < 1.0:
        _fail("escape_bound.fx_fraction", fraction, "a fraction of the platform weight from 0 (no bound) to below 1")
    return ratio, fraction


def _points(data: dict, key: str, field: str, count: int | None) -> np.ndarray:
    """The points of ``key``: ``count`` of them, or (None) from MIN_CABLES to
    MAX_CABLES."""
    value = data.get(key)
    if not isinstance(value, list):
        _fail(field, value, f"a list of {count or f'{MIN_CABLES} to {MAX_CABLES}'} points [x, y, z]")
    if count is None and not MIN_CABLES <= len(value) <= MAX_CABLES:
        _fail(field, f"{len(value)} points", f"{MIN_CABLES} to {MAX_CABLES} points, one per cable")
    if count is not None and len(value) != count:
        _fail(field, f"{len(value)} points", f"exactly {count} points (one per cable, as many as winches)")
    rows = []
    for i, point in enumerate(value):
        if not isinstance(point, list) or len(point) != 3:
            _fail(f"{field}[{i}]", point, "a point [x, y, z]")
        rows.append([_number({"v": c}, "v", f"{field}[{i}]") for c in point])
    return np.array(rows, dtype=float)


def _section(data: dict, unit: float) -> tuple[float, tuple, tuple]:
    section = data.get("cross_section", {})
    if not isinstance(section, dict):
        _fail("cross_section", section, "a mapping with altitude, rpy, start")
    altitude = _number(section, "altitude", "cross_section.altitude", default=0.0) * unit
    rpy = section.get("rpy", [0.0, 0.0, 0.0])
    if not isinstance(rpy, list) or len(rpy) != 3:
        _fail("cross_section.rpy", rpy, "[roll, pitch, yaw] in radians")
    rpy = tuple(_number({"v": v}, "v", "cross_section.rpy") for v in rpy)
    start = section.get("start", [0.0, 0.0])
    if not isinstance(start, list) or len(start) != 2:
        _fail("cross_section.start", start, "[x, y] in the file's length unit")
    start = tuple(_number({"v": v}, "v", "cross_section.start") * unit for v in start)
    return altitude, rpy, start


def robot_from_dict(data: Any, source: str = "<dict>") -> Robot:
    """Validate a parsed configuration and build the SI robot."""
    if data is None:
        raise ConfigError(f"robot file: {source!r} is empty, expected a YAML mapping")
    if not isinstance(data, dict):
        _fail("robot file", type(data).__name__, "a YAML mapping")
    check_keys(data, KEYS[""], "", source)
    for key in ("cable", "platform", "cross_section", "escape_bound"):
        if isinstance(data.get(key), dict):
            check_keys(data[key], KEYS[key], key, source)
    unit_name = data.get("length_unit", "m")
    if not isinstance(unit_name, str) or unit_name not in LENGTH_UNITS:
        _fail("length_unit", unit_name, "one of " + ", ".join(LENGTH_UNITS))
    unit = LENGTH_UNITS[unit_name]

    winches = _points(data, "winches", "winches", None) * unit
    attachments = _points(data, "attachments", "attachments", len(winches)) * unit
    for name, points in (("winches", winches), ("attachments", attachments)):
        k = int(np.argmax(np.abs(points).max(axis=1)))
        if np.abs(points[k]).max() > MAX_COORDINATE:
            _fail(f"{name}[{k}]", points[k].tolist(), f"coordinates within {MAX_COORDINATE:g} m")
    for i in range(len(winches)):
        for j in range(i + 1, len(winches)):
            if np.allclose(winches[i], winches[j], rtol=0.0, atol=1e-9):
                _fail(f"winches[{j}]", winches[j].tolist(), f"a point distinct from winches[{i}]")

    cable = data.get("cable")
    if not isinstance(cable, dict):
        _fail("cable", cable, "a mapping with young_modulus, diameter, linear_density, max_tension")
    platform = data.get("platform")
    if not isinstance(platform, dict):
        _fail("platform", platform, "a mapping with mass")
    altitude, rpy, start = _section(data, unit)
    escape = _escape_bound(data)
    per_cable = _per_cable(data, cable, len(winches), unit, unit_name, source)
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str) or not name:
        _fail("name", name, "a non-empty string")

    robot = Robot(
        name=name,
        winches=winches,
        attachments=attachments,
        young_modulus=_number(cable, "young_modulus", "cable.young_modulus (Pa)", positive=True),
        diameter=_number(cable, "diameter", f"cable.diameter ({unit_name})", positive=True) * unit,
        linear_density=_number(cable, "linear_density", "cable.linear_density (kg/m)", positive=True),
        max_tension=_number(cable, "max_tension", "cable.max_tension (N)", positive=True),
        platform_mass=_number(platform, "mass", "platform.mass (kg)", positive=True),
        ground_altitude=_number(data, "ground_altitude", f"ground_altitude ({unit_name})", default=0.0)
        * unit,
        section_altitude=altitude,
        section_rpy=rpy,
        start_xy=start,
        gravity=_number(data, "gravity", "gravity (m/s^2)", positive=True, default=GRAVITY),
        escape_rest_ratio=escape[0],
        escape_fx_fraction=escape[1],
        source=source,
        per_cable=per_cable,
        has_section=isinstance(data.get("cross_section"), dict),
        clearance=_clearance(data, unit, unit_name),
        obstacles=_obstacles(data, unit, unit_name, source),
        body=_body(platform, attachments, unit, unit_name, source),
    )
    _check_physical(robot)
    _check_obstacles(robot)
    return robot


def _coordinates(value: Any, count: int, field: str, what: str) -> list[float]:
    if not isinstance(value, list) or len(value) != count:
        _fail(field, value, what)
    return [_number({"v": v}, "v", field) for v in value]


def _box(box: dict, field: str, unit_name: str) -> tuple[list[float], list[float]]:
    """The corners (min, max) of a box mapping, in the file's unit, max above
    min on every axis."""
    low = _coordinates(box.get("min"), 3, f"{field}.min ({unit_name})", "a corner [x, y, z]")
    high = _coordinates(box.get("max"), 3, f"{field}.max ({unit_name})", "a corner [x, y, z]")
    for axis, a, b in zip("xyz", low, high):
        if not a < b:
            _fail(f"{field}.max ({unit_name})", high, f"a corner above min in every axis ({axis}: {b:g} is not "
                  f"above {a:g})")
    return low, high


def _obstacles(data: dict, unit: float, unit_name: str, source: str) -> tuple[Obstacle, ...]:
    """The file's obstacles: a list of {name, box: {min, max}} or {name,
    cylinder: {center, radius, z}}, in the file's length unit."""
    value = data.get("obstacles", [])
    if not isinstance(value, list):
        _fail("obstacles", value, "a list of obstacles, each {name, box: {min, max}} or {name, cylinder: "
              "{center, radius, z}}")
    if len(value) > MAX_OBSTACLES:
        _fail("obstacles", f"{len(value)} obstacles", f"at most {MAX_OBSTACLES}")
    found: list[Obstacle] = []
    for k, entry in enumerate(value):
        field = f"obstacles[{k}]"
        if not isinstance(entry, dict):
            _fail(field, entry, "a mapping {name, box: {min, max}} or {name, cylinder: {center, radius, z}}")
        check_keys(entry, KEYS["obstacles"], field, source)
        name = entry.get("name")
        if not isinstance(name, str) or not name.strip():
            _fail(f"{field}.name", name, "a non-empty string (it names the obstacle in the interference margin)")
        if any(o.name == name for o in found):
            _fail(f"{field}.name", name, "a name no other obstacle has")
        if name == PLATFORM_BODY:
            _fail(f"{field}.name", name, f"another name ({PLATFORM_BODY!r} names the platform's body)")
        shapes = [key for key in ("box", "cylinder") if key in entry]
        if len(shapes) != 1:
            _fail(field, sorted(entry), "exactly one shape: box (with min, max) or cylinder (with center, radius, z)")
        shape = shapes[0]
        body = entry[shape]
        if not isinstance(body, dict):
            _fail(f"{field}.{shape}", body, "a mapping" + (" with min, max" if shape == "box" else
                                                           " with center, radius, z"))
        check_keys(body, KEYS[shape], f"{field}.{shape}", source)
        if shape == "box":
            low, high = _box(body, f"{field}.box", unit_name)
            numbers = tuple(v * unit for v in (*low, *high))
        else:
            centre = _coordinates(body.get("center"), 2, f"{field}.cylinder.center ({unit_name})",
                                  "the axis' [x, y]")
            radius = _number(body, "radius", f"{field}.cylinder.radius ({unit_name})", positive=True)
            low, high = _coordinates(body.get("z"), 2, f"{field}.cylinder.z ({unit_name})",
                                     "[z_min, z_max], its bottom and top")
            if not low < high:
                _fail(f"{field}.cylinder.z ({unit_name})", [low, high], "[z_min, z_max] with z_min below z_max")
            numbers = tuple(v * unit for v in (*centre, radius, low, high)) + (0.0,)
        for v in numbers:
            if abs(v) > MAX_COORDINATE:
                _fail(f"{field}.{shape}", list(numbers), f"coordinates within {MAX_COORDINATE:g} m")
        found.append(Obstacle(name, shape, numbers))
    return tuple(found)


#: How far an attachment point may lie off its body's surface [m] (rounding of
#: the file's numbers and of the hull).
ON_SURFACE = 1e-6


def _faces_at(planes: np.ndarray, point: np.ndarray) -> list[int]:
    """The faces of ``planes`` through ``point`` (within ON_SURFACE)."""
    return [f for f in range(len(planes)) if abs(planes[f, :3] @ point - planes[f, 3]) <= ON_SURFACE]


def _lever_pair(attachments: np.ndarray) -> tuple[int, int]:
    """Two attachment points whose vectors from G are the farthest from parallel."""
    best, pair = -1.0, (0, 1)
    for i in range(len(attachments)):
        for j in range(i + 1, len(attachments)):
            c = float(np.linalg.norm(np.cross(attachments[i], attachments[j])))
            if c > best:
                best, pair = c, (i, j)
    return pair


def _hull(points: np.ndarray):
    """(planes (F, 4), vertices) of the convex hull of ``points``, coplanar
    facets merged; None when the points span no volume.  Flat (or fewer than
    four) points are told by their spread first: importing scipy.spatial costs
    a loaded robot 0.16 s, which MARIONET-CRANE's coplanar points need not pay."""
    scale = max(float(np.abs(points).max()), 1e-3)
    centred = points - points.mean(axis=0)
    if len(points) < 4 or np.linalg.svd(centred, compute_uv=False)[-1] <= 1e-9 * scale:
        return None
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(points)
    except (QhullError, ValueError):
        return None
    if hull.volume <= 1e-9 * scale**3:
        return None
    planes = np.c_[hull.equations[:, :3], -hull.equations[:, 3]]  # n . x <= h
    planes = planes[np.unique(np.round(planes / [1, 1, 1, scale], 9), axis=0, return_index=True)[1]]
    return planes, points[hull.vertices]


def _body(platform: dict, attachments: np.ndarray, unit: float, unit_name: str, source: str) -> Body | None:
    """The platform's body: the file's box or hull of points ("none": no body),
    else the hull of the attachment points (none when they span no volume, as
    a flat platform's do, or when one of them lies inside the hull of the
    others); every attachment point on its surface."""
    value = platform.get("body")
    if isinstance(value, str) and value.strip().lower() == "none":
        return None
    if value is None:
        found = _hull(attachments)
        given = "attachments"
        if found is None:
            return None
    else:
        if not isinstance(value, dict):
            _fail("platform.body", value, "a mapping {box: {min, max}} or {points: [[x, y, z], ...]}, or none")
        check_keys(value, KEYS["body"], "platform.body", source)
        shapes = [k for k in ("box", "points") if k in value]
        if len(shapes) != 1:
            _fail("platform.body", sorted(value), "exactly one of box (with min, max) or points")
        given = shapes[0]
        if given == "box":
            box = value["box"]
            if not isinstance(box, dict):
                _fail("platform.body.box", box, "a mapping with min, max")
            check_keys(box, KEYS["box"], "platform.body.box", source)
            low, high = _box(box, "platform.body.box", unit_name)
            corners = np.array([[x, y, z] for x in (low[0], high[0]) for y in (low[1], high[1])
                                for z in (low[2], high[2])]) * unit
            found = _hull(corners)
        else:
            points = value["points"]
            if not isinstance(points, list) or len(points) < 4:
                _fail(f"platform.body.points ({unit_name})", points, "at least 4 points [x, y, z]")
            found = _hull(np.array([_coordinates(p, 3, f"platform.body.points[{k}] ({unit_name})", "a point "
                                                 "[x, y, z]") for k, p in enumerate(points)]) * unit)
            if found is None:
                _fail(f"platform.body.points ({unit_name})", points, "points spanning a volume (these are flat)")
    planes, vertices = found
    if given == "attachments" and any(not _faces_at(planes, p) for p in attachments):
        return None  # an attachment point inside the hull of the others: no default body
    if len(planes) > MAX_BODY_FACES:
        _fail("platform.body", f"a hull of {len(planes)} faces", f"at most {MAX_BODY_FACES} faces")
    for i, p in enumerate(attachments):
        off = float((planes[:, :3] @ p - planes[:, 3]).max())
        if abs(off) > ON_SURFACE:
            where = "inside" if off < 0 else "outside"
            _fail(f"attachments[{i}]", (p / unit).tolist(), f"a point on the platform body's surface (it is "
                  f"{abs(off):.3g} m {where} the {given} body; give platform.body so that every cable is "
                  "attached on it)")
    a, b = _lever_pair(attachments)
    if np.linalg.norm(np.cross(attachments[a], attachments[b])) < 1e-9:
        _fail("platform.body", given, "attachment points not all on one line through G (the body's "
              "orientation is taken from them)")
    return Body(planes, vertices, given)


def _check_obstacles(robot: Robot) -> None:
    """A winch within its cable's clearance of an obstacle would put every pose
    out (the cable starts there): refused, naming both."""
    from .interference import BOX, CYLINDER, obstacle_sdf

    rows = robot.obstacle_rows
    for k, o in enumerate(robot.obstacles):
        for i in range(robot.n_cables):
            row = rows[k * robot.n_cables + i]
            a = robot.winches[i]
            # (the kernel's Python function: loading a robot compiles nothing)
            d = float(obstacle_sdf.py_func(BOX if o.shape == "box" else CYLINDER, row, 2, *a))
            if d < row[8]:
                raise ConfigError(
                    f"obstacles[{k}] ({o.name}): winch {i + 1} at {a.tolist()} m is {d:.4g} m from this "
                    f"{o.describe()}, within its cable's radius plus clearance ({row[8]:.4g} m), so every pose "
                    "would be out; expected an obstacle clear of the winches (model a post up to below its pulley)")


def _clearance(data: dict, unit: float, unit_name: str) -> float:
    """The file's interference clearance [m]: a non-negative length, 0 by default."""
    value = _number(data, "clearance", f"clearance ({unit_name})", default=0.0)
    if value < 0.0:
        _fail(f"clearance ({unit_name})", value, "a non-negative length between cables beyond their radii")
    return value * unit


def _per_cable(data: dict, cable: dict, n: int, unit: float, unit_name: str, source: str) -> np.ndarray | None:
    """(n, 4) young_modulus, diameter [m], linear_density, max_tension of the
    file's ``cables`` list (each key optional, the cable block's otherwise), or
    None when every entry is the cable block's."""
    entries = data.get("cables")
    if entries is None:
        return None
    if not isinstance(entries, list) or len(entries) != n:
        _fail("cables", f"{len(entries)} entries" if isinstance(entries, list) else entries,
              f"a list of {n} mappings (one per winch, in order; {{}} keeps the cable block's), each with some of "
              f"{', '.join(KEYS['cables'])}")
    rows = []
    for i, entry in enumerate(entries):
        if not isinstance(entry, dict):
            _fail(f"cables[{i}]", entry, f"a mapping with some of {', '.join(KEYS['cables'])} ({{}}: the cable "
                  "block's)")
        check_keys(entry, KEYS["cables"], f"cables[{i}]", source)
        merged = {**{k: cable[k] for k in KEYS["cables"] if k in cable}, **entry}
        rows.append([_number(merged, "young_modulus", f"cables[{i}].young_modulus (Pa)", positive=True),
                     _number(merged, "diameter", f"cables[{i}].diameter ({unit_name})", positive=True) * unit,
                     _number(merged, "linear_density", f"cables[{i}].linear_density (kg/m)", positive=True),
                     _number(merged, "max_tension", f"cables[{i}].max_tension (N)", positive=True)])
    rows = np.array(rows)
    block = [rows[:, 0] == _number(cable, "young_modulus", "cable.young_modulus (Pa)"),
             rows[:, 1] == _number(cable, "diameter", f"cable.diameter ({unit_name})") * unit,
             rows[:, 2] == _number(cable, "linear_density", "cable.linear_density (kg/m)"),
             rows[:, 3] == _number(cable, "max_tension", "cable.max_tension (N)")]
    return None if np.all(block) else rows


def _check_physical(robot: Robot) -> None:
    """Refuse what cannot be a suspended cable robot, with the reason."""
    values = {
        "cable.young_modulus (Pa)": robot.young_modulus, "cable.diameter (m)": robot.diameter,
        "cable.linear_density (kg/m)": robot.linear_density, "cable.max_tension (N)": robot.max_tension,
        "platform.mass (kg)": robot.platform_mass, "gravity (m/s^2)": robot.gravity,
    }
    for field, (lo, hi) in RANGES.items():
        if not lo <= values[field] <= hi:
            _fail(field, values[field], f"a value between {lo:g} and {hi:g} for a cable robot")
    for i, row in enumerate(robot.per_cable if robot.per_cable is not None else ()):
        for k, name in enumerate(("young_modulus (Pa)", "diameter (m)", "linear_density (kg/m)", "max_tension (N)")):
            lo, hi = RANGES[f"cable.{name}"]
            if not lo <= row[k] <= hi:
                _fail(f"cables[{i}].{name}", float(row[k]), f"a value between {lo:g} and {hi:g} for a cable robot")
    if robot.winches[:, 2].max() <= robot.ground_altitude:
        _fail("winches", "every winch at or below the ground", "a winch above the ground: cables pull towards "
              "their winches and the weight pulls down, so nothing could hold the platform up")
    # Straight cables from a platform below the middle of the winches: the 6x6
    # wrench matrix must have full rank, or some motion of the platform is held
    # by no cable (collinear or coincident winches, attachment points all at G).
    centre = robot.winches.mean(axis=0)
    g = np.array([centre[0], centre[1], 0.5 * (robot.winches[:, 2].min() + max(robot.ground_altitude,
                                                                                    centre[2] - 50.0))])
    b = g + robot.attachments
    u = robot.winches - b
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    size = max(robot.platform_size, 1e-3)
    wrench = np.vstack([u.T, np.cross(robot.attachments, u).T / size])
    sigma = np.linalg.svd(wrench, compute_uv=False)
    needed = min(6, robot.n_cables)  # fewer cables: each must pull in a direction of its own
    if not sigma[needed - 1] > MIN_WRENCH_RANK_RATIO * sigma[0]:
        rank = int(np.sum(sigma > MIN_WRENCH_RANK_RATIO * sigma[0]))
        raise ConfigError(
            f"winches, attachments: the cables' wrench matrix has rank {rank} < {needed} at G = "
            f"({g[0]:.3g}, {g[1]:.3g}, {g[2]:.3g}) m: some motion of the platform is held by no cable "
            "(collinear or coincident winches, or attachment points all at G?)")


def load_robot(path: str | Path | None = None) -> Robot:
    """Load and validate a robot file; ``None`` loads the built-in MARIONET-CRANE.

    The file is read strictly (config_file.py): at most 1 MB of UTF-8 YAML,
    no aliases, no duplicate or unknown keys."""
    path = Path(path) if path is not None else default_robot_path()
    data = parse_yaml(read_text(path, "robot file"), str(path), "robot file")
    return robot_from_dict(data, source=str(path))
