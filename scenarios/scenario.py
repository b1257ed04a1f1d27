"""The scenario: everything that defines a run, as a frozen, validated dataclass tree.

It imports parameter types only (no MuJoCo): building the plant, the person and the on-board
computer from a scenario is ``friwalk_mj.assembly``'s job. ``dataclasses.replace`` varies a
scenario and cannot make an invalid one: every field is checked where it is set, with an error
that names it. Dotted overrides (``--set guidance.T_d=0.02``) are in
``friwalk_mj.scenarios.overrides``.
"""

from __future__ import annotations

import dataclasses
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

from friwalk_mj.controllers.bangbang import BangBangParams
from friwalk_mj.controllers.brakes import BrakeSpec
from friwalk_mj.controllers.estimation import ESTIMATOR_KINDS
from friwalk_mj.controllers.guidance import GuidanceParams
from friwalk_mj.controllers.monitor import MonitorParams
from friwalk_mj.controllers.path import Path
from friwalk_mj.controllers.validation import (
    InvalidParameter,
    free_params,
    in_range,
    integer,
    number,
    one_of,
    plain_fields,
    up_to,
)
from friwalk_mj.faults import FaultParams
from friwalk_mj.people import PersonParams
from friwalk_mj.plugins import absolute, check_name
from friwalk_mj.sensors import SensorParams
from friwalk_mj.walker_spec import PACKAGED_MODEL, WalkerSpec, absolute_model

PLANTS: tuple[str, ...] = ("mujoco", "unicycle")
ESTIMATORS: tuple[str, ...] = ESTIMATOR_KINDS

# Limits of the scenario's own fields, each a physical bound with room to spare:
MAX_DURATION = 86_400.0  # [s] one day: no walk lasts longer
CONTROL_PERIOD_RANGE = (0.001, 0.1)  # [s] brakes steered at 10 Hz to 1 kHz
MAX_COORDINATE = 1e5  # [m] 100 km from the origin: a map, not a mistake
MAX_HEADING = 100.0  # [rad] an initial heading, wrapped or not
MAX_GOAL_TOLERANCE = 10.0  # [m]
MAX_PATH_LENGTH = 1e5  # [m] one piece, as long as the map
MAX_CURVATURE = 100.0  # [1/m] a 1 cm radius: far tighter than a walker turns
MAX_SEED = 2**64 - 1
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._+-]{0,99}")


class ScenarioError(InvalidParameter):
    """A scenario name, key or value that does not exist or does not fit; says what is allowed."""


@dataclass(frozen=True)
class PathPiece:
    """One piece of a path given piece by piece: a straight segment or a circular arc.

    Attributes:
        length: arc length of the piece [m], in (0, 1e5].
        curvature: signed curvature [1/m], > 0 turning left; 0 (the default) is straight;
            else at least ``controllers.path.MIN_CURVATURE`` (1e-5) in size.
        radius: the arc's signed radius [m] (> 0 left), instead of the curvature: the
            curvature is then 1/radius. Leave it unset for a straight piece or when the
            curvature is given.
    """

    length: float
    curvature: float = 0.0
    radius: float | None = None

    def __post_init__(self) -> None:
        up_to("path.pieces", "length", self.length, MAX_PATH_LENGTH, "m")
        in_range("path.pieces", "curvature", self.curvature, -MAX_CURVATURE, MAX_CURVATURE, "1/m")
        if self.radius is not None:
            number("path.pieces", "radius", self.radius)
            if not abs(self.radius) >= 1.0 / MAX_CURVATURE:
                raise ScenarioError(
                    f"path.pieces.radius must be at least {1.0 / MAX_CURVATURE:g} m in size "
                    f"(signed, > 0 left), got {self.radius!r}"
                )
            if self.curvature != 0.0:
                raise ScenarioError(
                    "path.pieces: give a piece's curvature or its radius, not both "
                    f"(curvature={self.curvature!r}, radius={self.radius!r})"
                )

    @property
    def signed_curvature(self) -> float:
        """The piece's curvature [1/m], from ``curvature`` or ``radius``."""
        return 1.0 / self.radius if self.radius is not None else float(self.curvature)


@dataclass(frozen=True)
class PathSpec:
    """The path, in one of two forms (the other left empty):

    - ``waypoints``: (x, y) points [m] joined by straight legs, each interior corner rounded by
      a tangent arc of ``corner_radius`` (``controllers.path.Path.from_waypoints``);
    - ``pieces``: straight segments and arcs laid end to end from ``start`` with ``heading``
      (``controllers.path.Path.from_pieces``), for paths that waypoints cannot express (a
      U-turn, a loop, arcs of different radii).

    Setting one form through :meth:`replace` (as ``--set`` and scenario files do) clears the
    other and its fields. A field of the other form away from its default is refused, not
    ignored: a waypoints path starts at its first waypoint along its first leg, and a path of
    pieces sets its arcs' radii in the pieces.

    Attributes:
        waypoints: (x, y) points [m]; the path starts at the first.
        corner_radius: radius of the arcs that round the corners of a waypoints path [m].
        start: (x, y) start point of a path given by pieces [m].
        heading: heading at the start of a path given by pieces [rad].
        pieces: the pieces, in order.
    """

    waypoints: tuple[tuple[float, float], ...] = ()
    corner_radius: float = 1.0
    start: tuple[float, float] = (0.0, 0.0)
    heading: float = 0.0
    pieces: tuple[PathPiece, ...] = ()

    def __post_init__(self) -> None:
        points = self.waypoints
        if isinstance(points, str | bytes) or not isinstance(points, Sequence):
            raise ScenarioError(f"path.waypoints must be a list of [x, y] points, got {points!r}")
        for i, point in enumerate(points):
            if isinstance(point, str | bytes) or not isinstance(point, Sequence) or len(point) != 2:
                raise ScenarioError(f"path.waypoints[{i}] must be an [x, y] pair, got {point!r}")
            for value in point:
                in_range("path", f"waypoints[{i}]", value, -MAX_COORDINATE, MAX_COORDINATE, "m")
        # As tight as a piece's radius may be (MAX_CURVATURE); the legs bound it from above.
        in_range(
            "path", "corner_radius", self.corner_radius, 1.0 / MAX_CURVATURE, MAX_PATH_LENGTH, "m"
        )
        start = self.start
        if isinstance(start, str | bytes) or not isinstance(start, Sequence) or len(start) != 2:
            raise ScenarioError(f"path.start must be an [x, y] pair, got {start!r}")
        for value in start:
            in_range("path", "start", value, -MAX_COORDINATE, MAX_COORDINATE, "m")
        in_range("path", "heading", self.heading, -MAX_HEADING, MAX_HEADING, "rad")
        pieces = self.pieces
        if isinstance(pieces, str | bytes) or not isinstance(pieces, Sequence):
            raise ScenarioError(f"path.pieces must be a list of pieces, got {pieces!r}")
        for i, piece in enumerate(pieces):
            if not isinstance(piece, PathPiece):
                raise ScenarioError(
                    f"path.pieces[{i}] must be a piece such as {{length = 2.0, radius = 1.0}}, "
                    f"got {piece!r}"
                )
        if bool(points) == bool(pieces):
            raise ScenarioError(
                "path needs either waypoints (with corner_radius) or pieces (with start and "
                "heading), not " + ("both" if points else "neither")
            )
        default = _PATH_DEFAULTS
        if points and (tuple(start) != default["start"] or self.heading != default["heading"]):
            raise ScenarioError(
                f"path.start and path.heading place a path given by pieces (got start={start!r}, "
                f"heading={self.heading!r}); a path given by waypoints starts at its first "
                "waypoint along its first leg (to give pieces instead, set path.pieces too)"
            )
        if pieces and self.corner_radius != default["corner_radius"]:
            raise ScenarioError(
                f"path.corner_radius (got {self.corner_radius!r}) rounds the corners of a path "
                "given by waypoints; a path given by pieces sets each arc's radius in its pieces "
                "(to give waypoints instead, set path.waypoints too)"
            )
        try:
            self.build()
        except InvalidParameter as error:
            raise ScenarioError(f"path: {error}") from None

    def build(self) -> Path:
        """The arc-length parametrised path."""
        if self.pieces:
            return Path.from_pieces(
                self.start,
                self.heading,
                [(piece.length, piece.signed_curvature) for piece in self.pieces],
            )
        return Path.from_waypoints(self.waypoints, self.corner_radius)

    def start_pose(self) -> tuple[float, float, float]:
        """(x [m], y [m], heading [rad]) at the path's start: where a walker starts on it."""
        path = self.build()
        x, y = path.start
        return (x, y, path.heading(0.0))

    def replace(self, **changes: Any) -> PathSpec:
        """A copy with ``changes``; giving waypoints clears pieces and giving pieces clears
        waypoints, so a path can be switched from one form to the other in one step."""
        for form, other in PATH_FORMS.items():
            if changes.get(form) and other not in changes:
                changes[other] = ()
                for name in FORM_FIELDS[other]:
                    changes.setdefault(name, _PATH_DEFAULTS[name])
        return dataclasses.replace(self, **changes)


PATH_FORMS: dict[str, str] = {"waypoints": "pieces", "pieces": "waypoints"}
"""Each form of a :class:`PathSpec` and the other one."""
FORM_FIELDS: dict[str, tuple[str, ...]] = {
    "waypoints": ("corner_radius",),
    "pieces": ("start", "heading"),
}
"""Each form's fields besides its list: a path of the other form leaves them at their defaults."""
_PATH_DEFAULTS: dict[str, Any] = {f.name: f.default for f in dataclasses.fields(PathSpec)}


_GROUPS: dict[str, type] = {
    "path": PathSpec,
    "person": PersonParams,
    "guidance": GuidanceParams,
    "bangbang": BangBangParams,
    "brake": BrakeSpec,
    "walker": WalkerSpec,
    "sensors": SensorParams,
    "faults": FaultParams,
    "monitor": MonitorParams,
}


@dataclass(frozen=True)
class Scenario:
    """Everything that defines a run.

    Attributes:
        name: a name (letters, digits, ``.``, ``_``, ``+``, ``-``; not a path): the run
            folder's default name under ``runs/``.
        description: one line for ``friwalk list``.
        path: the path that both the person and the guidance follow.
        initial_pose: (x [m], y [m], theta [rad]) of the rear-axle mid-point, at rest.
        person: the scripted person.
        controller: the brake guidance: ``paper`` (the CDC 2015 law), ``bangbang`` (the hybrid
            on/off baseline), ``none`` (brakes released), or a user's own as
            ``package.module:factory`` or ``path/to/file.py:factory`` (``friwalk_mj.plugins``).
        guidance: the paper controller's parameters (and T_d, the comfort threshold the
            metrics refer to, for every controller).
        bangbang: the bang-bang controller's parameters.
        controller_params: a user controller's parameters (names to numbers, text or
            booleans), handed to its factory as they are.
        plant: ``mujoco`` (the MJCF walker) or ``unicycle`` (the paper's model of the same walker).
        brake: the brake: its kind (``viscous``, the paper's, or ``friction``), a friction
            brake's capacity and the actuator lag.
        walker: the walker's MJCF, payload, floor friction and slope.
        estimator: where the guidance gets wheel speeds and human torques: ``coupled`` (one
            Kalman filter over both wheels with the full wheel-coordinate model), ``paper`` (the
            paper's per-wheel filters), ``oracle`` (the plant's true values, for comparison),
            or ``adaptive`` (a Kalman filter of the push with the payload identified by
            recursive least squares, the slope from the IMU and a wheel-slip test).
        sensors: encoder, IMU and localisation figures; localisation is truth plus their noise.
        faults: injected sensor, brake and push faults (none by default).
        monitor: thresholds of the on-board fault checks.
        duration: longest simulated time [s], in (0, 86400]: above 0 and at most one day; the
            run ends earlier when the path is completed.
        seed: seed of every random source of the run, an integer in [0, 2^64 - 1].
        control_period: guidance and person update period [s], in [0.001, 0.1] and a whole
            multiple of the plant's physics step.
        goal_tolerance: the path counts as completed when the walker crosses the normal line at
            the path's end within this lateral distance of the end point [m], in (0, 10].
    """

    name: str
    description: str
    path: PathSpec
    initial_pose: tuple[float, float, float]
    person: PersonParams = field(default_factory=PersonParams)
    controller: str = "paper"
    guidance: GuidanceParams = field(default_factory=GuidanceParams)
    bangbang: BangBangParams = field(default_factory=BangBangParams)
    controller_params: dict[str, float | str | bool] = field(default_factory=dict)
    plant: Literal["mujoco", "unicycle"] = "mujoco"
    brake: BrakeSpec = field(default_factory=BrakeSpec)
    walker: WalkerSpec = field(default_factory=WalkerSpec)
    estimator: Literal["coupled", "paper", "oracle", "adaptive"] = "coupled"
    sensors: SensorParams = field(default_factory=SensorParams)
    faults: FaultParams = field(default_factory=FaultParams)
    monitor: MonitorParams = field(default_factory=MonitorParams)
    duration: float = 120.0
    seed: int = 0
    control_period: float = 0.01
    goal_tolerance: float = 1.0

    def __post_init__(self) -> None:
        # Stored as Python numbers: numpy's are refused by JSON, so by the run's scenario.json.
        plain_fields(self)
        if not isinstance(self.name, str) or not NAME_PATTERN.fullmatch(self.name):
            raise ScenarioError(
                f"name must be 1-100 letters, digits, '.', '_', '+' or '-' (a name, not a "
                f"path; --out chooses the folder), got {self.name!r}"
            )
        if not isinstance(self.description, str):
            raise ScenarioError(f"description must be text, got {self.description!r}")
        for key, cls in _GROUPS.items():
            value = getattr(self, key)
            if not isinstance(value, cls):
                raise ScenarioError(
                    f"{key} must be a {cls.__name__}, got {type(value).__name__} {value!r}"
                )
        try:
            check_name(self.controller)
        except InvalidParameter as error:
            raise ScenarioError(str(error)) from None
        # A controller file as an absolute path: the run is the same wherever it is run again.
        object.__setattr__(self, "controller", absolute(self.controller))
        try:  # the scenario's own copy
            params = free_params("", "controller_params", self.controller_params)
        except InvalidParameter as error:
            raise ScenarioError(str(error)) from None
        object.__setattr__(self, "controller_params", params)
        one_of("", "plant", self.plant, PLANTS)
        one_of("", "estimator", self.estimator, ESTIMATORS)
        pose = self.initial_pose
        if isinstance(pose, str | bytes) or not isinstance(pose, Sequence) or len(pose) != 3:
            raise ScenarioError(f"initial_pose must be 3 numbers [x, y, theta], got {pose!r}")
        in_range("initial_pose", "x", pose[0], -MAX_COORDINATE, MAX_COORDINATE, "m")
        in_range("initial_pose", "y", pose[1], -MAX_COORDINATE, MAX_COORDINATE, "m")
        in_range("initial_pose", "theta", pose[2], -MAX_HEADING, MAX_HEADING, "rad")
        up_to("", "duration", self.duration, MAX_DURATION, "s")
        in_range("", "control_period", self.control_period, *CONTROL_PERIOD_RANGE, "s")
        integer("", "seed", self.seed, 0, MAX_SEED)
        up_to("", "goal_tolerance", self.goal_tolerance, MAX_GOAL_TOLERANCE, "m")


def to_dict(scenario: Scenario) -> dict[str, Any]:
    """The scenario as plain data (nested dicts), ready for JSON."""
    return dataclasses.asdict(scenario)


FILE_KEYS: tuple[str, ...] = ("controller", "person.kind", "walker.model")
"""The keys whose value may name a file of one's own: a controller's or a person's module
(``path/to/file.py:factory``) and a walker's MJCF. A scenario keeps such a path absolute; a
relative one is taken from the current folder, or from a scenario file's own folder."""


def absolute_file(key: str, value: str, folder: str | os.PathLike[str] | None = None) -> str:
    """The value of the :data:`FILE_KEYS` key ``key`` with a relative file path in it taken
    from ``folder`` (the current folder when None); a name that is not a file's as it is."""
    return absolute_model(value, folder) if key == "walker.model" else absolute(value, folder)


def own_file(key: str, value: str) -> str | None:
    """The file the :data:`FILE_KEYS` key ``key``'s ``value`` names, or None (a built-in
    piece, an importable module, the packaged walker)."""
    if key == "walker.model":
        return None if value == PACKAGED_MODEL else value
    target, sep, _ = value.rpartition(":")
    return target if sep and target.endswith(".py") else None


def file_value(scenario: Scenario, key: str) -> str:
    """The scenario's value of the dotted :data:`FILE_KEYS` key ``key``."""
    value: Any = scenario
    for part in key.split("."):
        value = getattr(value, part)
    return str(value)
