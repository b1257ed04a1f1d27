"""Rerun recordings of runs: the one module of the project that imports rerun.

Entity tree (timeline ``sim_time``, a duration in seconds):

    world                      static: view coordinates (right-handed, z up)
    world/path                 static: the desired path, a line strip just above the floor
    world/tunnel               static: the safety tunnel's edges, |l| = sqrt(2 T_d) either side
    world/trajectory/NNNNN     the travelled path at ``trail_rate``, one line strip per chunk (a
                               strip growing within its chunk: cost and size linear in run time)
    world/target               a controller's virtual target (its diagnostic ``target_s``, on the path)
    world/walker               Transform3D of the walker body: (x, y, z0), yaw theta, at ``pose_rate``
    world/walker/geometry/...  static: the geoms of the walker body and its descendants, in its frame
    world/walker/<part>/...    Transform3D of each moving part (rear wheels on their axles, caster
                               forks on their swivels, from the columns wheel_angle_* and
                               caster_swivel_*) at ``pose_rate``, its geoms under it, in its frame
    world/walker/handles       Arrows3D: the forward handle forces at the handles [0.01 m/N]
    brakes/  comfort/  errors/  wheels/  torques/    scalar series, every tick (``wheels/load_*``:
                               the rear wheels' normal loads, NaN for the ideal plant)
    controller/<name>          the controller's diagnostics (columns ``ctrl_<name>``), every tick

A recording of several runs (:func:`record_runs`, ``friwalk compare``) puts each run's entities
under its label after the first component (:func:`place`): ``world/<label>/walker``,
``brakes/<label>/left``, ...; the path and the tunnel are drawn once.

The layout (:func:`default_blueprint`) shows every series in a plot of at most
``MAX_LEGEND_SERIES`` series, grouped in tabs; it is sent with the first block.

Estimate columns ``est_<key>`` are plotted beside the truth they estimate (``est_wheel_speed_left``
as ``wheels/est_speed_left``); estimates of series that have no plot go under ``estimates/``.

Cost: everything temporal goes through ``send_columns`` (about 0.2 us per row and column), and the
file is flushed after each chunk of ``RECORDING_CHUNK_TICKS`` ticks; a run that fails or is
interrupted sends the rest before it closes, and one that is killed leaves a recording readable up
to its last chunk (without the RRD footer that only ``close`` writes: ``rerun rrd verify --check-footers
false``; the viewer and ``rerun.chunk.RrdReader(path).stream()`` read it).
"""

from __future__ import annotations

import math
import os
import re
import shutil
import sys
import tempfile
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from friwalk_mj.controllers.validation import InvalidParameter
from friwalk_mj.geometry import PARTS, Shape, walker_geometry
from friwalk_mj.records import DIAGNOSTIC_PREFIX

if TYPE_CHECKING:
    import mujoco

TIMELINE = "sim_time"
APP_ID = "friwalk"
VIEWER_PORT = 9876  # Rerun's default
VIEWER_URL = f"rerun+http://127.0.0.1:{VIEWER_PORT}/proxy"

Color = tuple[int, int, int]
LEFT: Color = (31, 119, 180)
RIGHT: Color = (255, 127, 14)
LEFT_EST: Color = (140, 200, 250)
RIGHT_EST: Color = (255, 200, 120)
NEUTRAL: Color = (90, 90, 90)
ACCENT: Color = (214, 39, 40)
OTHER: Color = (44, 160, 44)
TUNNEL: Color = (150, 210, 150)
# The travelled path of each walker of a recording, in order (the first: a single run's).
TRAIL_COLORS: tuple[Color, ...] = (ACCENT, (148, 103, 189), (140, 86, 75), (227, 119, 194))


def _lighter(color: Color) -> Color:
    """``color`` halfway to white: the second walker's series beside the first's."""
    r, g, b = color
    return ((r + 255) // 2, (g + 255) // 2, (b + 255) // 2)


PATH_HEIGHT = 0.005  # [m] above the floor, so the path is not hidden by it
FORCE_SCALE = 0.01  # [m/N] arrow length per newton of handle force


class _Series(NamedTuple):
    entity: str
    column: str
    name: str
    color: Color


_SCALARS: tuple[_Series, ...] = (
    _Series("brakes/left", "level_left", "left", LEFT),
    _Series("brakes/right", "level_right", "right", RIGHT),
    _Series("brakes/applied_left", "applied_left", "left applied", LEFT_EST),
    _Series("brakes/applied_right", "applied_right", "right applied", RIGHT_EST),
    _Series("brakes/hold", "hold", "hold", NEUTRAL),
    _Series("comfort/V", "V", "V", LEFT),
    _Series("errors/l", "l", "l [m]", LEFT),
    _Series("errors/theta_tilde", "theta_tilde", "θ̃ [rad]", RIGHT),
    _Series("errors/lateral_slip", "lateral_slip", "lateral slip [m/s]", NEUTRAL),
    _Series("wheels/speed_left", "wheel_speed_left", "left [rad/s]", LEFT),
    _Series("wheels/speed_right", "wheel_speed_right", "right [rad/s]", RIGHT),
    _Series("wheels/load_left", "rear_load_left", "left load [N]", LEFT),
    _Series("wheels/load_right", "rear_load_right", "right load [N]", RIGHT),
    _Series("torques/tau_h_left", "tau_h_left", "human left [N m]", LEFT),
    _Series("torques/tau_h_right", "tau_h_right", "human right [N m]", RIGHT),
    _Series("torques/tau_b_left", "tau_b_left", "brake left [N m]", (23, 190, 207)),
    _Series("torques/tau_b_right", "tau_b_right", "brake right [N m]", ACCENT),
)
_PLOTS: tuple[tuple[str, str], ...] = (
    ("brakes", "Brake levels"),
    ("comfort", "Comfort V and T_d"),
    ("errors", "Tracking errors"),
    ("wheels", "Wheel speeds"),
    ("torques", "Wheel torques"),
)
_POSE_KEYS = ("t", "x", "y", "theta", "force_left", "force_right")
CONTROLLER_TARGET = DIAGNOSTIC_PREFIX + "target_s"
_DIAGNOSTIC_COLORS: tuple[Color, ...] = (LEFT, RIGHT, OTHER, ACCENT, NEUTRAL, (148, 103, 189))
REQUIRED_KEYS: tuple[str, ...] = tuple(dict.fromkeys((*_POSE_KEYS, *(s.column for s in _SCALARS))))
# Columns that turn the walker's moving parts in the 3D view when a block has them.
PART_KEYS: tuple[str, ...] = tuple(PARTS.values())
EST_PREFIX = "est_"


def _estimate_series(key: str) -> _Series:
    """Where an estimate column is plotted: beside its truth, else under ``estimates/``."""
    base = key.removeprefix(EST_PREFIX)
    for truth in _SCALARS:
        if truth.column == base:
            parent, leaf = truth.entity.rsplit("/", 1)
            color = {LEFT: LEFT_EST, RIGHT: RIGHT_EST}.get(truth.color, truth.color)
            return _Series(f"{parent}/est_{leaf}", key, f"{truth.name} (est)", color)
    return _Series(f"estimates/{_entity_name(base)}", key, base, NEUTRAL)


def _entity_name(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_\-]", "_", name) or "_"


class RecordingError(ValueError):
    """A file that cannot be read as a recording (missing, not RRD, or cut beyond repair)."""


# Rerun names the first message a cut file lacks: "Message payload (start N, length L) exceeds
# file size". Its header (8 bytes of kind, 8 of length) ends at N.
_CUT_MESSAGE = re.compile(r"Message payload \(start (\d+), length \d+\) exceeds file size")
_MESSAGE_HEADER_BYTES = 16


def _chunks(path: Path) -> list[Any]:
    """The recording's chunks. A file without its footer (a killed run) is scanned whole; one
    cut inside a message (killed while writing it) is read up to the message before the cut.

    Raises:
        RecordingError: ``path`` is missing, or not a recording that can be read.
    """
    from rerun.chunk import RrdReader

    if not path.is_file():
        raise RecordingError(f"{path}: no such recording file")
    with warnings.catch_warnings():
        # Expected for a killed run's file: Rerun then scans the whole file, which is all we do.
        warnings.filterwarnings("ignore", message="RRD file has no footer")
        try:
            return list(RrdReader(path).stream().to_chunks())
        except (RuntimeError, ValueError) as error:
            cut = _CUT_MESSAGE.search(str(error))
            if cut is None:
                raise RecordingError(f"{path} cannot be read as a recording: {error}") from None
        whole = path.read_bytes()[: int(cut.group(1)) - _MESSAGE_HEADER_BYTES]
        with tempfile.TemporaryDirectory(prefix="friwalk-rrd-") as folder:
            copy = Path(folder) / path.name
            copy.write_bytes(whole)
            try:
                return list(RrdReader(copy).stream().to_chunks())
            except (RuntimeError, ValueError) as error:
                raise RecordingError(f"{path} cannot be read as a recording: {error}") from None


class ViewerUnavailable(InvalidParameter):
    """``spawn`` asked for a live viewer that cannot start here; says why and what to do."""


def viewer_unavailable() -> str | None:
    """Why a Rerun viewer cannot be spawned on this machine, or None when it can (as far as can
    be told without starting it: a viewer that starts without a display stalls for ~20 s).

    On Linux the viewer needs a display: ``WAYLAND_DISPLAY``, or ``DISPLAY`` naming a remote
    display (``host:0``, as ssh -X sets) or a local one whose X socket exists.
    """
    viewer = Path(sys.executable).with_name("rerun")
    if not viewer.is_file() and shutil.which("rerun") is None:
        return "the Rerun viewer (`rerun`) is not installed"
    if not sys.platform.startswith("linux") or os.environ.get("WAYLAND_DISPLAY"):
        return None
    display = os.environ.get("DISPLAY", "")
    if not display:
        return "there is no display (DISPLAY and WAYLAND_DISPLAY are unset)"
    if display.startswith(":"):
        number = display[1:].split(".")[0]
        if not Path(f"/tmp/.X11-unix/X{number}").exists():
            return f"the display {display} does not exist (no X server socket for it)"
    return None


def tunnel_edges(path_xy: np.ndarray, T_d: float) -> tuple[np.ndarray, np.ndarray]:
    """The safety tunnel's two edges beside the path polyline, as 3D strips just above the floor.

    V = (l^2 + theta~^2) / 2 <= T_d bounds the lateral error by |l| <= sqrt(2 T_d), reached when
    the walker is parallel to the path (theta~ = 0); with a heading error the bound is tighter.
    The edges are the path offset by that distance along its normals (the polyline's averaged
    segment directions); on arcs tighter than the offset the inner edge folds over itself.
    """
    xy = np.asarray(path_xy, dtype=float)
    half = math.sqrt(2.0 * T_d)
    d = np.gradient(xy, axis=0)
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    normal = np.column_stack((-d[:, 1], d[:, 0]))
    z = np.full((len(xy), 1), PATH_HEIGHT)
    left = np.hstack((xy + half * normal, z))
    right = np.hstack((xy - half * normal, z))
    return left, right


def _nanoseconds(t: np.ndarray) -> np.ndarray:
    """Times [s] as the whole nanoseconds Rerun keeps, rounded: given seconds, Rerun cuts off
    the rest, and a tick summed to 2.0099999999999997 s would be recorded at 2.009999999 s."""
    return np.rint(np.asarray(t, dtype=float) * 1e9).astype(np.int64).astype("timedelta64[ns]")


def _yaw_quaternions(theta: np.ndarray) -> np.ndarray:
    """Rotations about z by ``theta`` [rad] as Rerun quaternions (x, y, z, w), shape (N, 4)."""
    q = np.zeros((len(theta), 4))
    q[:, 2] = np.sin(0.5 * theta)
    q[:, 3] = np.cos(0.5 * theta)
    return q


def _turned(q0: np.ndarray, axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """q0 * q(axis, angle): a frame q0 (x, y, z, w) turned by each ``angle`` [rad] about
    ``axis`` (unit, in its own frame), shape (N, 4)."""
    half = 0.5 * np.asarray(angle, dtype=float)
    qa = np.column_stack((np.outer(np.sin(half), axis), np.cos(half)))  # (x, y, z, w)
    x0, y0, z0, w0 = q0
    x1, y1, z1, w1 = qa.T
    return np.column_stack(
        (
            w0 * x1 + x0 * w1 + y0 * z1 - z0 * y1,
            w0 * y1 - x0 * z1 + y0 * w1 + z0 * x1,
            w0 * z1 + x0 * y1 - y0 * x1 + z0 * w1,
            w0 * w1 - x0 * x1 - y0 * y1 - z0 * z1,
        )
    )


def _decimate(t: np.ndarray, period: float, last_bin: int) -> tuple[np.ndarray, int]:
    """Indices of the first tick in each new ``period``-long bin of time, and the last bin."""
    bins = np.floor(t / period + 1e-9).astype(np.int64)
    _, first = np.unique(bins, return_index=True)
    first = first[bins[first] > last_bin]
    return first, int(bins[-1]) if len(bins) else last_bin


def _archetype(shape: Shape) -> rr.AsComponents:
    """The Rerun archetype that draws one walker shape (in the walker's frame)."""
    color = [shape.rgba]
    rot = rr.Quaternion(xyzw=shape.quaternion)
    pos, size = shape.position, shape.size
    if shape.kind == "box":
        return rr.Boxes3D(
            half_sizes=[size[:3]], centers=[pos], quaternions=[rot], colors=color, fill_mode="solid"
        )
    if shape.kind == "cylinder":
        return rr.Cylinders3D(
            lengths=[2 * size[1]], radii=[size[0]], centers=[pos], quaternions=[rot],
            colors=color, fill_mode="solid",
        )  # fmt: skip
    if shape.kind == "sphere":
        return rr.Ellipsoids3D(
            half_sizes=[[size[0]] * 3], centers=[pos], colors=color, fill_mode="solid"
        )
    if shape.kind == "ellipsoid":
        return rr.Ellipsoids3D(
            half_sizes=[size], centers=[pos], quaternions=[rot], colors=color, fill_mode="solid"
        )
    if shape.kind == "capsule":
        # Rerun's capsule runs from its origin along +z; MuJoCo's is centred on the geom.
        axis = _rotate_z(shape.quaternion)
        return rr.Capsules3D(
            lengths=[2 * size[1]], radii=[size[0]], translations=[pos - axis * size[1]],
            quaternions=[rot], colors=color,
        )  # fmt: skip
    assert shape.vertices is not None and shape.faces is not None  # a mesh has them
    return rr.Mesh3D(
        vertex_positions=shape.vertices, triangle_indices=shape.faces, albedo_factor=shape.rgba
    )


def _rotate_z(q: np.ndarray) -> np.ndarray:
    """The z axis rotated by the quaternion q = (x, y, z, w)."""
    x, y, z, w = q
    return np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])


# A legend lists at most this many series before it covers its plot (and the viewer cuts the
# list short): every time-series view of a recording shows this many at most.
MAX_LEGEND_SERIES = 3

# The time-series panels of a recording, by the entities (unprefixed) they plot; entities of
# this list that a recording lacks (an estimate not made) are simply empty.
_PANELS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("Brake levels", ("brakes/left", "brakes/right")),
    ("Brakes applied, hold", ("brakes/applied_left", "brakes/applied_right", "brakes/hold")),
    ("Comfort V and T_d", ("comfort/V", "comfort/T_d")),
    ("Tracking errors", ("errors/l", "errors/theta_tilde")),
    ("Lateral slip", ("errors/lateral_slip",)),
    ("Left wheel speed", ("wheels/speed_left", "wheels/est_speed_left")),
    ("Right wheel speed", ("wheels/speed_right", "wheels/est_speed_right")),
    ("Rear wheel loads", ("wheels/load_left", "wheels/load_right")),
    ("Left wheel torques", ("torques/tau_h_left", "torques/est_tau_h_left", "torques/tau_b_left")),
    (
        "Right wheel torques",
        ("torques/tau_h_right", "torques/est_tau_h_right", "torques/tau_b_right"),
    ),
)
WALKER_TAB = "Walker"
# Constants drawn once however many walkers a recording holds.
_SHARED_ENTITIES = ("comfort/T_d",)


def place(entity: str, prefix: str) -> str:
    """``entity`` of a walker named ``prefix`` in a recording of several: ``brakes/left`` ->
    ``brakes/<prefix>/left``, ``world/walker`` -> ``world/<prefix>/walker``; unchanged for ''."""
    if not prefix:
        return entity
    head, _, tail = entity.partition("/")
    return f"{head}/{_entity_name(prefix)}/{tail}" if tail else f"{head}/{_entity_name(prefix)}"


def _pack(
    title: str, entities: Sequence[str], prefixes: Sequence[str]
) -> list[tuple[str, list[str]]]:
    """Views of ``title`` plotting ``entities`` for each prefix, at most MAX_LEGEND_SERIES
    series each; a split view is titled with the series it shows."""
    per_entity = [
        (e, [place(e, p) for p in (prefixes[:1] if e in _SHARED_ENTITIES else prefixes)])
        for e in entities
    ]
    packs: list[list[tuple[str, list[str]]]] = []
    for entity, paths in per_entity:
        for start in range(0, len(paths), MAX_LEGEND_SERIES):
            part = paths[start : start + MAX_LEGEND_SERIES]
            last = packs[-1] if packs else None
            if last is not None and sum(len(p) for _, p in last) + len(part) <= MAX_LEGEND_SERIES:
                last.append((entity, part))
            else:
                packs.append([(entity, part)])
    if len(packs) == 1:
        return [(title, packs[0][0][1] + [p for _, ps in packs[0][1:] for p in ps])]
    return [
        (
            f"{title}: {', '.join(dict.fromkeys(e.rsplit('/', 1)[-1] for e, _ in pack))}",
            [p for _, ps in pack for p in ps],
        )
        for pack in packs
    ]


def series_views(
    columns: Sequence[str] = (),
    controller: str = "",
    prefixes: Sequence[str] = ("",),
    extra: Sequence[tuple[str, Sequence[str]]] = (),
) -> list[tuple[str, str, list[str]]]:
    """The time-series views of a recording as (tab, title, entity paths): ``extra`` panels
    (entity paths as they are) and the fixed panels in the tab ``Walker``, the estimates without
    a truth to sit beside (``estimates/``) in ``Estimates``, the controller's diagnostics in
    ``Controller``; none with more than MAX_LEGEND_SERIES series.

    ``columns`` are the recorded series' columns (``est_*`` and ``ctrl_*`` decide the dynamic
    panels); ``prefixes`` the walkers' entity prefixes (``place``), one for a single run.
    """
    views: list[tuple[str, str, list[str]]] = []
    for title, paths in extra:
        for start in range(0, len(paths), MAX_LEGEND_SERIES):
            views.append((WALKER_TAB, title, list(paths[start : start + MAX_LEGEND_SERIES])))
    for title, entities in _PANELS:
        views += [(WALKER_TAB, *view) for view in _pack(title, entities, prefixes)]
    others = [
        _estimate_series(k).entity
        for k in dict.fromkeys(columns)
        if k.startswith(EST_PREFIX) and _estimate_series(k).entity.startswith("estimates/")
    ]
    if others:
        views += [("Estimates", *view) for view in _pack("Other estimates", others, prefixes)]
    diagnostics = [
        f"controller/{_entity_name(k.removeprefix(DIAGNOSTIC_PREFIX))}"
        for k in dict.fromkeys(columns)
        if k.startswith(DIAGNOSTIC_PREFIX)
    ]
    if diagnostics:
        title = f"Controller {controller}".strip()
        views += [("Controller", *view) for view in _pack(title, diagnostics, prefixes)]
    return views


def default_blueprint(
    path_xy: np.ndarray | None = None,
    controller: str = "",
    columns: Sequence[str] = (),
    prefixes: Sequence[str] = ("",),
    extra: Sequence[tuple[str, Sequence[str]]] = (),
) -> rrb.Blueprint:
    """The layout a recording opens with: the world beside tabs of time-series grids
    (:func:`series_views`: at most MAX_LEGEND_SERIES series per plot, so that no legend hides
    its plot or cuts its list short), every legend in the plot's top-left corner.

    With ``path_xy`` the 3D camera starts above and behind the path's centre, looking at it from
    a distance that shows the whole path (the viewer's own default frames the origin).
    """
    tabs: dict[str, list[rrb.TimeSeriesView]] = {}
    for tab, name, paths in series_views(columns, controller, prefixes, extra):
        tabs.setdefault(tab, []).append(
            rrb.TimeSeriesView(
                origin="/",
                contents=[f"+ /{path}" for path in paths],
                name=name,
                plot_legend=rrb.PlotLegend(corner=rrb.Corner2D.LeftTop, visible=True),
            )
        )
    order = sorted(tabs, key=lambda tab: tab != WALKER_TAB)  # the walker's tab first, open
    plots = [rrb.Grid(*tabs[tab], grid_columns=2, name=tab) for tab in order]
    eye = None
    if path_xy is not None and len(path_xy):
        lo, hi = path_xy.min(axis=0), path_xy.max(axis=0)
        centre, extent = 0.5 * (lo + hi), float(max(np.max(hi - lo), 2.0))
        eye = rrb.EyeControls3D(
            kind=rrb.Eye3DKind.Orbital,
            position=[float(centre[0]), float(centre[1]) - 0.7 * extent, 0.6 * extent],
            look_target=[float(centre[0]), float(centre[1]), 0.0],
            eye_up=[0.0, 0.0, 1.0],
        )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="world", name="World", eye_controls=eye),
            rrb.Tabs(*plots, active_tab=0),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


# Ticks gathered into one recording chunk per entity (20 s at the default 10 ms). Rerun keeps an
# index entry of every chunk in memory until it writes the file's footer (about 2 kB each,
# measured): a chunk per 500-tick block grew a 3600 s run by 33 MB, one per 2000 ticks by 16 MB.
# The price: a run killed by SIGKILL loses up to this many ticks of its recording.
RECORDING_CHUNK_TICKS = 2000


class Recorder:
    """Writes one run to an .rrd file and/or a spawned viewer, in chunks of ``chunk_ticks``.

    Args:
        out_file: the .rrd file to write, or None for a viewer only.
        spawn: also open a Rerun viewer and stream to it.
        recording_id: the recording's id (e.g. scenario name and seed).
        path_xy: the desired path as a polyline, shape (N, 2) [m].
        T_d: the comfort threshold drawn beside V [m^2 ~ rad^2].
        model: the compiled walker model, for its geometry and handle sites.
        walker_body: the walker's body in ``model``; its frame is ``world/walker``.
        estimate_keys: ``est_*`` columns the blocks will carry (styled up front; columns found
            later are styled when first seen).
        controller: the controller's name, the title of its diagnostics' plot.
        pose_rate: rate of the 3D poses and handle arrows [Hz].
        trail_rate: rate of the travelled-path strip [Hz]; each sample repeats the whole strip.
        chunk_ticks: ticks gathered before they are sent and flushed (``close`` sends the rest).
        entity_prefix: the walker's name in a recording of several (``place``: its entities
            are ``world/<prefix>/walker``, ``brakes/<prefix>/left``, ..., its series named
            ``<prefix> left``); '' for a recording of one run.
        stream: a recording stream another owner opened, saves and closes (then ``out_file``
            is None, no ``spawn``, and the owner sends the blueprint); None opens its own.
        run_index: the walker's index in a recording of several: its colours (0: the plain
            ones, 1 and up lighter) and its trail's.

    The blueprint (``default_blueprint``) of a stream the Recorder opens is sent with the first
    block, when the columns (estimates, the controller's diagnostics) are known.
    """

    def __init__(
        self,
        out_file: Path | None,
        *,
        spawn: bool = False,
        recording_id: str,
        path_xy: np.ndarray,
        T_d: float,
        model: mujoco.MjModel,
        walker_body: str = "chassis",
        estimate_keys: Sequence[str] = (),
        controller: str = "",
        pose_rate: float = 30.0,
        trail_rate: float = 5.0,
        chunk_ticks: int = RECORDING_CHUNK_TICKS,
        entity_prefix: str = "",
        stream: rr.RecordingStream | None = None,
        run_index: int = 0,
    ) -> None:
        path_xy = np.asarray(path_xy, dtype=float)
        if path_xy.ndim != 2 or path_xy.shape[1] != 2 or len(path_xy) < 2:
            raise ValueError(f"path_xy must have shape (N >= 2, 2), got {path_xy.shape}")
        if not np.all(np.isfinite(path_xy)):
            raise ValueError("path_xy contains non-finite values")
        if not (math.isfinite(T_d) and T_d > 0.0):
            raise ValueError(f"T_d must be finite and > 0, got {T_d!r}")
        for name, rate in (("pose_rate", pose_rate), ("trail_rate", trail_rate)):
            if not (math.isfinite(rate) and rate > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {rate!r}")
        bad = [k for k in estimate_keys if not k.startswith(EST_PREFIX) or k == EST_PREFIX]
        if bad:
            raise ValueError(f"estimate keys must look like '{EST_PREFIX}<series>', got {bad}")
        if stream is not None and (out_file is not None or spawn):
            raise ValueError("a shared stream records to its owner's sinks: no out_file, no spawn")
        if out_file is None and not spawn and stream is None:
            raise ValueError("nothing to record to: give out_file, spawn=True, or both")
        if run_index < 0:
            raise ValueError(f"run_index must be >= 0, got {run_index!r}")

        self._prefix = entity_prefix
        self._trail_color = TRAIL_COLORS[run_index % len(TRAIL_COLORS)]
        self._run_index = run_index
        self._owns_stream = stream is None
        self._blueprint_args = (np.asarray(path_xy, float), controller)
        self._blueprint_sent = not self._owns_stream
        self._T_d = float(T_d)
        self._spawn = spawn
        self._pose_period = 1.0 / pose_rate
        self._trail_period = 1.0 / trail_rate
        self._closed = False
        self._last_t = -math.inf
        self._chunk_ticks = chunk_ticks
        self._gathered: list[dict[str, np.ndarray]] = []
        self._gathered_ticks = 0
        self._pose_bin = -(2**62)
        self._trail_bin = -(2**62)
        self._trail_last: np.ndarray | None = None  # last trail point of the previous block
        self._trail_blocks = 0
        self._estimates: dict[str, _Series] = {}
        self._diagnostics: dict[str, _Series] = {}
        seg = np.linalg.norm(np.diff(path_xy, axis=0), axis=1)
        self._path_xy = path_xy
        self._path_s = np.concatenate(([0.0], np.cumsum(seg)))

        geometry = walker_geometry(model, walker_body)
        self._z0 = geometry.z0
        self._handles = geometry.handles
        self._parts = geometry.parts
        self._part_paths: dict[str, str] = {"": "world/walker"}
        for part in geometry.parts:  # parents before children
            self._part_paths[part.name] = (
                f"{self._part_paths[part.parent]}/{_entity_name(part.name)}"
            )

        declared = [_estimate_series(k) for k in dict.fromkeys(estimate_keys)]
        self._rec = (
            stream if stream is not None else rr.RecordingStream(APP_ID, recording_id=recording_id)
        )
        if stream is None:  # its own stream: spawn the viewer if asked, then the sinks
            if spawn:
                # rr.spawn searches PATH for the viewer; prefer the one installed beside this
                # Python (an un-activated venv has it there but not on PATH).
                viewer = Path(sys.executable).with_name("rerun")
                rr.spawn(
                    port=VIEWER_PORT,
                    connect=False,
                    executable_path=str(viewer) if viewer.is_file() else None,
                    recording=self._rec,
                )
            if out_file is None:
                self._rec.connect_grpc(VIEWER_URL)
            elif spawn:
                self._rec.set_sinks(rr.GrpcSink(VIEWER_URL), rr.FileSink(Path(out_file)))
            else:
                self._rec.save(Path(out_file))

        log = self._log
        log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        path3 = np.column_stack((path_xy, np.full(len(path_xy), PATH_HEIGHT)))
        log("world/path", rr.LineStrips3D([path3], colors=[OTHER], radii=[0.01]), static=True)
        log(
            "world/tunnel",
            rr.LineStrips3D(list(tunnel_edges(path_xy, T_d)), colors=[TUNNEL], radii=[0.005]),
            static=True,
        )
        for shape in geometry.shapes:
            where = self._part_paths.get(shape.part, "world/walker")
            log(f"{where}/geometry/{_entity_name(shape.name)}", _archetype(shape), static=True)
        if entity_prefix:
            top = float(max(self._handles[:, 2].max(), 0.0)) + 0.15
            log(
                "world/walker/label",
                rr.Points3D([[0.0, 0.0, top]], labels=[entity_prefix], colors=[self._trail_color]),
                static=True,
            )
        log(
            "world/walker/handles",
            rr.Arrows3D.from_fields(origins=self._handles, colors=[LEFT, RIGHT], radii=[0.01]),
            static=True,
        )
        log("world/target", rr.Points3D.from_fields(colors=[OTHER], radii=[0.03]), static=True)
        for series in _SCALARS:
            self._style(series)
        if self._owns_stream or run_index == 0:
            self._style(_Series("comfort/T_d", "", "T_d", NEUTRAL))
        for series in declared:
            self._estimates[series.column] = series
            self._style(series)
        self._flush()

    def _flush(self) -> None:
        # A viewer that is slow, closed or never started makes a blocking flush wait and raise
        # (gRPC gives up after ~6 s); with a viewer, start the flush without waiting for it.
        # ``disconnect`` still drains every sink and writes the file's footer.
        self._rec.flush(timeout_sec=0.0 if self._spawn else 1e38)

    def _diagnostic_series(self, key: str) -> _Series:
        name = key.removeprefix(DIAGNOSTIC_PREFIX)
        color = _DIAGNOSTIC_COLORS[len(self._diagnostics) % len(_DIAGNOSTIC_COLORS)]
        return _Series(f"controller/{_entity_name(name)}", key, name, color)

    def _log(self, entity: str, data: rr.AsComponents, static: bool = False) -> None:
        """Log at this walker's ``entity`` (``place``d under its prefix)."""
        if entity in ("world", "world/path", "world/tunnel"):
            if self._owns_stream or self._run_index == 0:  # shared by the walkers
                self._rec.log(entity, data, static=static)
            return
        self._rec.log(place(entity, self._prefix), data, static=static)

    def _send_columns(self, entity: str, **kwargs: Any) -> None:
        self._rec.send_columns(place(entity, self._prefix), **kwargs)

    def _style(self, series: _Series) -> None:
        name = f"{self._prefix} {series.name}" if self._prefix else series.name
        color = _lighter(series.color) if self._run_index else series.color
        self._log(series.entity, rr.SeriesLines(names=name, colors=[color]), static=True)

    def __enter__(self) -> Recorder:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def log_block(self, block: Mapping[str, np.ndarray]) -> None:
        """Log consecutive ticks: columns by the loop's ``SERIES_KEYS`` (plus ``est_*`` columns).

        Every column must be 1-D and as long as ``t``; ``t`` must not run backwards, within the
        block or from the previous one. NaN values are logged as they are (unguided diagnostics);
        poses that are not finite are left out of the 3D view. Unknown columns are ignored.
        """
        if self._closed:
            raise RuntimeError("log_block on a closed Recorder")
        missing = [k for k in REQUIRED_KEYS if k not in block]
        if missing:
            raise KeyError(f"block lacks columns {missing}; required: {list(REQUIRED_KEYS)}")
        t = np.asarray(block["t"], dtype=float)
        n = len(t)
        cols = {}
        for key, value in block.items():
            if (
                key in REQUIRED_KEYS
                or key in PART_KEYS
                or key.startswith((EST_PREFIX, DIAGNOSTIC_PREFIX))
            ):
                arr = np.asarray(value, dtype=float)
                if arr.shape != (n,):
                    raise ValueError(f"column {key!r} has shape {arr.shape}, expected ({n},)")
                cols[key] = arr
        if n == 0:
            return
        if not np.all(np.isfinite(t)):
            raise ValueError("column 't' contains non-finite times")
        if t[0] < self._last_t or np.any(np.diff(t) < 0.0):
            raise ValueError(
                f"time runs backwards: block starts at {t[0]} s after {self._last_t} s "
                "or is not sorted"
            )
        self._last_t = float(t[-1])
        if not self._blueprint_sent:
            path_xy, controller = self._blueprint_args
            self._rec.send_blueprint(
                default_blueprint(path_xy, controller, list(cols)),
                make_active=True,
                make_default=True,
            )
            self._blueprint_sent = True
        self._gathered.append(cols)
        self._gathered_ticks += n
        if self._gathered_ticks >= self._chunk_ticks:
            self._send()

    def _send(self) -> None:
        """Send the gathered ticks to the recording as one chunk per entity, and flush."""
        if not self._gathered:
            return
        parts, self._gathered, self._gathered_ticks = self._gathered, [], 0
        cols = {key: np.concatenate([part[key] for part in parts]) for key in parts[0]}
        t = cols["t"]
        n = len(t)
        send = self._send_columns
        times = [rr.TimeColumn(TIMELINE, duration=_nanoseconds(t))]
        for series in _SCALARS:
            send(
                series.entity,
                indexes=times,
                columns=rr.Scalars.columns(scalars=cols[series.column]),
            )
        if self._owns_stream or self._run_index == 0:  # one T_d line however many walkers
            send(
                "comfort/T_d",
                indexes=times,
                columns=rr.Scalars.columns(scalars=np.full(n, self._T_d)),
            )
        for key in cols:
            if key.startswith(EST_PREFIX):
                known = self._estimates.get(key)
                if known is None:
                    known = self._estimates[key] = _estimate_series(key)
                    self._style(known)
                send(known.entity, indexes=times, columns=rr.Scalars.columns(scalars=cols[key]))
            elif key.startswith(DIAGNOSTIC_PREFIX):
                known = self._diagnostics.get(key)
                if known is None:
                    known = self._diagnostics[key] = self._diagnostic_series(key)
                    self._style(known)
                send(known.entity, indexes=times, columns=rr.Scalars.columns(scalars=cols[key]))

        self._log_poses(t, cols)
        self._log_trail(t, cols)
        self._flush()

    def _log_poses(self, t: np.ndarray, cols: Mapping[str, np.ndarray]) -> None:
        idx, self._pose_bin = _decimate(t, self._pose_period, self._pose_bin)
        idx = np.union1d(idx, [len(t) - 1])  # the block's last pose, so a failed run ends there
        x, y, theta = cols["x"][idx], cols["y"][idx], cols["theta"][idx]
        ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(theta)
        idx, x, y, theta = idx[ok], x[ok], y[ok], theta[ok]
        if len(idx) == 0:
            return
        m = len(idx)
        times = [rr.TimeColumn(TIMELINE, duration=_nanoseconds(t[idx]))]
        send = self._send_columns
        send(
            "world/walker",
            indexes=times,
            columns=rr.Transform3D.columns(
                translation=np.column_stack((x, y, np.full(m, self._z0))),
                quaternion=_yaw_quaternions(theta),
            ),
        )
        for part in self._parts:  # the wheels turn and the casters swivel (zero when not given)
            angle = np.nan_to_num(cols[part.column][idx]) if part.column in cols else np.zeros(m)
            send(
                self._part_paths[part.name],
                indexes=times,
                columns=rr.Transform3D.columns(
                    translation=np.tile(part.position, (m, 1)),
                    quaternion=_turned(part.quaternion, part.axis, angle),
                ),
            )
        forces = np.nan_to_num(np.column_stack((cols["force_left"][idx], cols["force_right"][idx])))
        vectors = np.zeros((m, 2, 3))
        vectors[:, :, 0] = FORCE_SCALE * forces
        send(
            "world/walker/handles",
            indexes=times,
            columns=rr.Arrows3D.columns(vectors=vectors.reshape(-1, 3)).partition(np.full(m, 2)),
        )
        if CONTROLLER_TARGET not in cols:
            return
        s = cols[CONTROLLER_TARGET][idx]
        has_target = np.isfinite(s)
        if np.any(has_target):
            s = s[has_target]
            target = np.column_stack(
                (
                    np.interp(s, self._path_s, self._path_xy[:, 0]),
                    np.interp(s, self._path_s, self._path_xy[:, 1]),
                    np.full(len(s), 2 * PATH_HEIGHT),
                )
            )
            send(
                "world/target",
                indexes=[rr.TimeColumn(TIMELINE, duration=_nanoseconds(t[idx][has_target]))],
                columns=rr.Points3D.columns(positions=target),
            )

    def _log_trail(self, t: np.ndarray, cols: Mapping[str, np.ndarray]) -> None:
        """This block's stretch of the travelled path, as its own entity so that earlier
        stretches stay drawn (latest-at) without being sent again."""
        idx, self._trail_bin = _decimate(t, self._trail_period, self._trail_bin)
        idx = np.union1d(idx, [len(t) - 1])
        x, y = cols["x"][idx], cols["y"][idx]
        ok = np.isfinite(x) & np.isfinite(y)
        idx = idx[ok]
        if len(idx) == 0:
            return
        new = np.column_stack((x[ok], y[ok], np.full(len(idx), PATH_HEIGHT)))
        head = 0 if self._trail_last is None else 1
        points = new if self._trail_last is None else np.vstack((self._trail_last, new))
        self._trail_last = new[-1:]
        entity = f"world/trajectory/{self._trail_blocks:05d}"
        self._trail_blocks += 1
        self._log(
            entity,
            rr.LineStrips3D.from_fields(colors=[self._trail_color], radii=[0.008]),
            static=True,
        )
        strips = [points[: head + k + 1] for k in range(len(idx))]
        self._send_columns(
            entity,
            indexes=[rr.TimeColumn(TIMELINE, duration=_nanoseconds(t[idx]))],
            columns=rr.LineStrips3D.columns(strips=strips),
        )

    def close(self) -> None:
        """Send what is gathered, flush, write the file's footer and disconnect; calling it
        again does nothing."""
        if self._closed:
            return
        self._closed = True
        self._send()
        if not self._owns_stream:  # the owner flushes and closes the shared stream
            return
        if not self._blueprint_sent:  # a run without a single tick: the layout all the same
            path_xy, controller = self._blueprint_args
            self._rec.send_blueprint(default_blueprint(path_xy, controller), make_active=True)
        self._flush()
        self._rec.disconnect()


def record_runs(
    out_file: str | Path,
    runs: Sequence[tuple[str, Mapping[str, np.ndarray]]],
    *,
    recording_id: str,
    path_xy: np.ndarray,
    T_d: float,
    model: mujoco.MjModel,
    controller: str = "",
    extra: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None,
) -> Path:
    """One recording of several runs of one path: each run's walker, trail and series under its
    label (``place``: ``world/<label>/walker``, ``brakes/<label>/left``), all walkers in the same
    3D view and each quantity's series of every run in the same plot.

    ``runs`` are (label, series) with the columns :class:`Recorder` takes (a ``RunResult``'s
    series); ``extra`` maps further entity paths to (t [s], values), plotted under their first
    path component (e.g. ``difference/position_m``). Returns ``out_file``.
    """
    labels = [label for label, _ in runs]
    if not labels or len({_entity_name(label) for label in labels}) != len(labels):
        raise ValueError(f"the runs need distinct labels, got {labels}")
    out = Path(out_file)
    stream = rr.RecordingStream(APP_ID, recording_id=recording_id)
    stream.save(out)
    columns: dict[str, None] = {}
    for k, (label, series) in enumerate(runs):
        recorder = Recorder(
            None, recording_id=recording_id, path_xy=path_xy, T_d=T_d, model=model,
            controller=controller, entity_prefix=label, stream=stream, run_index=k,
        )  # fmt: skip
        n = len(series["t"])
        for start in range(0, max(n, 1), RECORDING_CHUNK_TICKS):
            recorder.log_block(
                {key: v[start : start + RECORDING_CHUNK_TICKS] for key, v in series.items()}
            )
        recorder.close()
        columns.update(dict.fromkeys(series))
    panels: dict[str, list[str]] = {}
    for entity, (t, values) in (extra or {}).items():
        stream.log(entity, rr.SeriesLines(names=entity.rsplit("/", 1)[-1]), static=True)
        stream.send_columns(
            entity,
            indexes=[rr.TimeColumn(TIMELINE, duration=_nanoseconds(t))],
            columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)),
        )
        panels.setdefault(entity.split("/", 1)[0], []).append(entity)
    stream.send_blueprint(
        default_blueprint(
            np.asarray(path_xy, float), controller, list(columns), labels, list(panels.items())
        ),
        make_active=True,
        make_default=True,
    )
    stream.flush(timeout_sec=1e38)
    stream.disconnect()
    return out


def _column_of(entity: str) -> str | None:
    """The series column an entity of :class:`Recorder` plots, None for the 3D and constants."""
    for series in _SCALARS:
        if series.entity == entity:
            return series.column
    parent, _, leaf = entity.rpartition("/")
    if parent == "controller":
        return DIAGNOSTIC_PREFIX + leaf
    if parent == "estimates":
        return EST_PREFIX + leaf
    if leaf.startswith("est_"):
        for series in _SCALARS:
            if _estimate_series(EST_PREFIX + series.column).entity == entity:
                return EST_PREFIX + series.column
    return None


def read_recording(path: str | Path, prefix: str = "") -> dict[str, np.ndarray]:
    """The per-tick scalar series of a ``recording.rrd`` back as arrays, by column name.

    Returns ``t`` [s] and every column the recording plots every tick (brake levels, V, l,
    theta_tilde, lateral slip, wheel speeds, torques, the estimates ``est_*`` and the
    controller's diagnostics ``ctrl_*``), in time order; the names and units are those of
    ``timeseries.parquet`` (docs/columns.md). The pose is recorded at the 3D view's rate only
    and is not returned. A recording without its footer (a run that was killed) is read up to
    its last complete block, and one cut inside a block up to the block before. Rows of a column that the recording lacks for some ticks are not
    filled: every returned column has the length of its own ticks, and ``t`` is that of the
    brake levels. ``prefix``: the walker of that label in a recording of several
    (:func:`record_runs`).

    Raises:
        RecordingError: ``path`` is missing, or not a recording that can be read.
    """
    import pyarrow as pa

    parts: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    for chunk in _chunks(Path(path)):
        if chunk.is_static:
            continue
        entity = chunk.entity_path.lstrip("/")
        if prefix:
            head, _, rest = entity.partition("/")
            label, _, tail = rest.partition("/")
            if label != _entity_name(prefix):
                continue
            entity = f"{head}/{tail}"
        column = _column_of(entity)
        if column is None:
            continue
        batch = chunk.to_record_batch()
        if "Scalars:scalars" not in batch.schema.names:
            continue
        t = batch.column(TIMELINE).cast(pa.int64()).to_numpy()
        values = batch.column("Scalars:scalars").flatten().to_numpy()
        parts.setdefault(column, []).append((t, values))
    series: dict[str, np.ndarray] = {}
    for column, pieces in parts.items():
        t = np.concatenate([p[0] for p in pieces])
        values = np.concatenate([p[1] for p in pieces]).astype(np.float64)
        order = np.argsort(t, kind="stable")
        if column == "level_left":
            series["t"] = 1e-9 * t[order]
        series[column] = values[order]
    return {"t": series.pop("t", np.zeros(0)), **series}
