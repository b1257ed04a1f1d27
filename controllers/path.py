"""Planned paths of straight segments and circular arcs, and the Frenet errors (docs/method.md, section 3).

A path is arc-length parametrised: point P(s) [m], tangent angle theta_d(s) [rad] and curvature
c(s) = d theta_d / ds [1/m], with c = 0 on segments and c = +-1/R on arcs (+ = left turn,
counter-clockwise). Curvature is piecewise constant and jumps at the joints.

Choices (docs/method.md, section 3):

- ``heading(s)`` is *unwrapped*: ``heading(0)`` lies in (-pi, pi] and theta_d is continuous along
  the whole path, so ``heading(s) - heading(0)`` is the integral of c. A loop ends at 2 pi, not 0.
  Angle differences used by the controller go through :func:`wrap_angle` (``frenet`` does this).
- At a joint s_j the piece that *starts* there is used: ``curvature(s_j)`` is the next piece's.
  At ``s = length`` the last piece's curvature is returned.
- Outside [0, length] the path is extended along the tangent of its first/last point: a straight
  line with constant heading and curvature 0. The virtual target may overshoot the end slightly,
  and the Frenet errors stay smooth there.
- ``project`` only returns arc lengths in [0, length] (the extensions are not searched).

The Frenet errors of a pose (x, y, theta) with respect to the target at arc length s are

    [p, l]^T = R(theta_d)^T ((x, y) - P(s)),    theta_tilde = wrap(theta - theta_d(s)),

p along the tangent, l > 0 to the left. For a unicycle (x' = v cos theta, y' = v sin theta,
theta' = omega) and a target moving at s', inside a piece:

    p' = -s' (1 - c l) + v cos(theta_tilde),  l' = -c s' p + v sin(theta_tilde),
    theta_tilde' = omega - c s'.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from friwalk_mj.controllers import exact
from friwalk_mj.controllers.angles import wrap_angle, wrap_angles_exact
from friwalk_mj.controllers.validation import InvalidParameter

Point = tuple[float, float]

JOIN_POSITION_TOL = 1e-9
"""Largest gap [m] allowed between consecutive pieces of a :class:`Path`."""
JOIN_HEADING_TOL = 1e-9
"""Largest heading jump [rad] allowed between consecutive pieces of a :class:`Path`."""
MIN_CURVATURE = 1e-5
"""Smallest size [1/m] of a piece's non-zero curvature in :meth:`Path.from_pieces` (a radius of
100 km). An arc's points are computed from its centre, 1 / c away, so rounding moves them by
about 4e-16 / c m: 4e-11 m here, well within :data:`JOIN_POSITION_TOL`, while a curvature of
1e-9 /m already breaks the joins (6e-8 m) and one of 1e-20 /m put a point of a 1 m arc 6 km off.
A gentler arc differs from a straight piece by its sagitta c L^2 / 8: give it curvature 0."""

_TAU = 2.0 * math.pi
# A turn smaller than this is treated as collinear: the heading jump it leaves is far below
# JOIN_HEADING_TOL.
_COLLINEAR_TURN = 1e-12
# Turns closer than this to pi are reversals (the corner arc would need an infinite tangent).
_REVERSAL_MARGIN = 1e-9


def _as_point(value: Any, what: str) -> Point:
    try:
        x, y = value
        point = (float(x), float(y))
    except (TypeError, ValueError) as exc:
        raise InvalidParameter(f"{what} is not an (x, y) pair: {value!r}") from exc
    if not (math.isfinite(point[0]) and math.isfinite(point[1])):
        raise InvalidParameter(f"{what} has non-finite coordinates {point!r}")
    return point


@dataclass(frozen=True)
class Segment:
    """Straight piece from ``start`` to ``end`` [m]; local arc length u in [0, length].

    P(u) = start + u (cos h, sin h), h = atan2(end - start) in (-pi, pi], curvature 0.
    Evaluation outside [0, length] continues the same line.
    """

    start: Point
    end: Point
    _ux: float = field(init=False, repr=False, compare=False)
    _uy: float = field(init=False, repr=False, compare=False)
    _heading: float = field(init=False, repr=False, compare=False)
    _length: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        start = _as_point(self.start, "Segment.start")
        end = _as_point(self.end, "Segment.end")
        dx, dy = end[0] - start[0], end[1] - start[1]
        heading = math.atan2(dy, dx)
        # frozen dataclass: derived values are cached through object.__setattr__.
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "end", end)
        object.__setattr__(self, "_heading", heading)
        object.__setattr__(self, "_ux", math.cos(heading))
        object.__setattr__(self, "_uy", math.sin(heading))
        object.__setattr__(self, "_length", math.hypot(dx, dy))

    @property
    def length(self) -> float:
        """|end - start| [m]."""
        return self._length

    @property
    def curvature(self) -> float:
        """0 [1/m]."""
        return 0.0

    def point(self, u: float) -> Point:
        """P(u) = start + u (cos h, sin h) [m]."""
        return (self.start[0] + u * self._ux, self.start[1] + u * self._uy)

    def heading(self, u: float) -> float:
        """Constant tangent angle h = atan2(end - start) [rad], in (-pi, pi]."""
        return self._heading


@dataclass(frozen=True)
class Arc:
    """Circular piece: centre [m], radius R [m], start angle a0 [rad], signed sweep [rad].

    a0 is the angle of the start point seen from the centre; sweep > 0 turns left
    (counter-clockwise, curvature +1/R), sweep < 0 turns right (curvature -1/R). |sweep| <= 2 pi.
    With kappa = sign(sweep)/R and local arc length u in [0, R |sweep|]:

        P(u) = centre + R (cos(a0 + kappa u), sin(a0 + kappa u)),
        h(u) = a0 + sign(sweep) pi/2 + kappa u   (continuous in u, not wrapped).

    Evaluation outside [0, length] continues around the circle.
    """

    center: Point
    radius: float
    start_angle: float
    sweep: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _as_point(self.center, "Arc.center"))
        for name in ("radius", "start_angle", "sweep"):
            value = float(getattr(self, name))
            if not math.isfinite(value):
                raise InvalidParameter(f"Arc.{name} must be finite, got {value!r}")
            object.__setattr__(self, name, value)
        if self.radius <= 0.0:
            raise InvalidParameter(f"Arc.radius must be > 0, got {self.radius!r}")
        if abs(self.sweep) > _TAU:
            raise InvalidParameter(f"Arc.sweep must lie in [-2 pi, 2 pi], got {self.sweep!r}")

    @property
    def length(self) -> float:
        """R |sweep| [m]."""
        return self.radius * abs(self.sweep)

    @property
    def curvature(self) -> float:
        """kappa = sign(sweep)/R [1/m] (a zero sweep counts by the sign of its zero)."""
        return math.copysign(1.0, self.sweep) / self.radius

    def point(self, u: float) -> Point:
        """P(u) = centre + R (cos(a0 + kappa u), sin(a0 + kappa u)) [m]."""
        phi = self.start_angle + self.curvature * u
        return (
            self.center[0] + self.radius * math.cos(phi),
            self.center[1] + self.radius * math.sin(phi),
        )

    def heading(self, u: float) -> float:
        """h(u) = a0 + sign(sweep) pi/2 + kappa u [rad], not wrapped."""
        return self.start_angle + math.copysign(math.pi / 2.0, self.sweep) + self.curvature * u


Piece = Segment | Arc


class FrenetErrors(NamedTuple):
    """Errors of a pose with respect to the target P(s).

    p: along-track error [m] (> 0 ahead of the target); l: cross-track error [m] (> 0 left of the
    path); theta_tilde: heading error theta - theta_d(s) wrapped into (-pi, pi] [rad].
    """

    p: float
    l: float
    theta_tilde: float


class Path:
    """A joined sequence of :class:`Segment` and :class:`Arc` pieces, arc-length parametrised.

    Consecutive pieces must meet within ``JOIN_POSITION_TOL`` [m] with tangent angles equal within
    ``JOIN_HEADING_TOL`` [rad] (modulo 2 pi); every piece must have positive length.
    See the module docstring for heading unwrapping, joints and the extension beyond the ends.
    """

    __slots__ = (
        "_end",
        "_end_heading",
        "_eval",
        "_joints",
        "_length",
        "_lengths",
        "_pieces",
        "_s0",
        "_start",
        "_start_heading",
    )

    def __init__(self, pieces: Sequence[Piece]) -> None:
        pieces = tuple(pieces)
        if not pieces:
            raise InvalidParameter("a Path needs at least one piece")
        for i, piece in enumerate(pieces):
            if not isinstance(piece, (Segment, Arc)):
                raise TypeError(
                    f"piece {i} must be a Segment or an Arc, got {type(piece).__name__}"
                )
            if not piece.length > 0.0:
                raise InvalidParameter(f"piece {i} ({type(piece).__name__}) has zero length")
        for i in range(1, len(pieces)):
            prev, nxt = pieces[i - 1], pieces[i]
            px, py = prev.point(prev.length)
            nx, ny = nxt.point(0.0)
            gap = math.hypot(nx - px, ny - py)
            if not gap <= JOIN_POSITION_TOL:
                raise InvalidParameter(
                    f"piece {i} ({type(nxt).__name__}) starts at ({nx:.12g}, {ny:.12g}), "
                    f"{gap:.3g} m from the end of piece {i - 1} at ({px:.12g}, {py:.12g}) "
                    f"(tolerance {JOIN_POSITION_TOL:g} m)"
                )
            jump = wrap_angle(nxt.heading(0.0) - prev.heading(prev.length))
            if not abs(jump) <= JOIN_HEADING_TOL:
                raise InvalidParameter(
                    f"piece {i} ({type(nxt).__name__}) starts with a heading {jump:.3g} rad off "
                    f"the end heading of piece {i - 1} (tolerance {JOIN_HEADING_TOL:g} rad)"
                )

        s0: list[float] = []
        lengths: list[float] = []
        evals: list[tuple[float, ...]] = []
        s = 0.0
        heading = wrap_angle(pieces[0].heading(0.0))
        for piece in pieces:
            if s0:
                # Unwrap: continue from the previous piece's end heading.
                heading += wrap_angle(piece.heading(0.0) - heading)
            s0.append(s)
            lengths.append(piece.length)
            if isinstance(piece, Segment):
                x0, y0 = piece.start
                evals.append((0.0, x0, y0, piece._ux, piece._uy, heading, 0.0, 0.0))
            else:
                cx, cy = piece.center
                k = piece.curvature
                evals.append((1.0, cx, cy, piece.radius, piece.start_angle, heading, k, 0.0))
                heading += k * piece.length
            s += piece.length
        self._pieces: tuple[Piece, ...] = pieces
        self._s0 = s0
        self._lengths = lengths
        self._eval = evals
        self._length = s
        self._joints = tuple(s0[1:])
        self._start = pieces[0].point(0.0)
        self._start_heading = self._eval[0][5]
        last = pieces[-1]
        self._end = last.point(last.length)
        self._end_heading = heading

    # construction from waypoints ---------------------------------------------------------------

    @classmethod
    def from_waypoints(cls, points: Sequence[Sequence[float]], corner_radius: float) -> Path:
        """Straight legs between waypoints, each interior corner rounded by a tangent arc.

        At an interior waypoint with signed turn angle phi (> 0 left) the corner is replaced by an
        arc of radius R = ``corner_radius`` [m] and sweep phi, tangent to both legs at distance
        t = R tan(|phi|/2) from the waypoint. Collinear interior waypoints get no arc (the two legs
        form one segment, with no joint there). If the corner arcs exactly use up a leg, that leg
        leaves no segment; a leftover shorter than about 1e-6 of the coordinate scale is dropped
        too, shifting the rest of the path by at most that much.

        Raises ValueError, naming the waypoint index, for fewer than two points, a point that is
        not a finite (x, y) pair, consecutive coincident points, a 180 degree reversal, a
        non-positive (or non-finite) corner_radius when a corner exists, and a radius whose
        tangent lengths at the two ends of a leg add up to more than the leg (or a radius so large,
        around 1e6 m and up, that the arc cannot be placed to 1e-9 m in floating point).
        """
        pts = list(points)
        if len(pts) < 2:
            raise InvalidParameter(f"a path needs at least two waypoints, got {len(pts)}")
        wps: list[Point] = []
        for i, p in enumerate(pts):
            wps.append(_as_point(p, f"waypoint {i}"))
        n = len(wps)
        scale = max(1.0, max(max(abs(x), abs(y)) for x, y in wps))

        legs: list[tuple[float, float, float]] = []  # (dx, dy, length)
        for k in range(n - 1):
            dx, dy = wps[k + 1][0] - wps[k][0], wps[k + 1][1] - wps[k][1]
            length = math.hypot(dx, dy)
            if length <= 1e-12 * scale:
                raise InvalidParameter(
                    f"waypoint {k + 1} coincides with waypoint {k} at {wps[k]!r} "
                    "(repeated consecutive waypoints)"
                )
            legs.append((dx, dy, length))

        turns = [0.0] * n  # signed turn angle at each waypoint, 0 at the ends
        for i in range(1, n - 1):
            ax, ay, _ = legs[i - 1]
            bx, by, _ = legs[i]
            phi = math.atan2(ax * by - ay * bx, ax * bx + ay * by)
            if math.pi - abs(phi) <= _REVERSAL_MARGIN:
                raise InvalidParameter(
                    f"waypoint {i} reverses the direction of travel (180 degree turn): "
                    "no tangent arc can round it"
                )
            turns[i] = 0.0 if abs(phi) <= _COLLINEAR_TURN else phi

        corners = [i for i in range(n) if turns[i] != 0.0]
        radius = float(corner_radius)
        if corners and not (math.isfinite(radius) and radius > 0.0):
            raise InvalidParameter(
                f"corner_radius must be finite and > 0 to round the corner at waypoint "
                f"{corners[0]}, got {corner_radius!r}"
            )
        tangents = [radius * math.tan(abs(phi) / 2.0) if phi != 0.0 else 0.0 for phi in turns]

        straights: list[float] = []
        for k, (_, _, length) in enumerate(legs):
            ta, tb = tangents[k], tangents[k + 1]
            rest = length - ta - tb
            if rest < -1e-9 * max(1.0, length):
                parts = [f"corner at waypoint {j} needs {tangents[j]:.6g} m" for j in (k, k + 1)]
                parts = [part for j, part in zip((k, k + 1), parts, strict=True) if tangents[j]]
                raise InvalidParameter(
                    f"corner_radius {radius:g} does not fit on the {length:.6g} m leg from "
                    f"waypoint {k} to waypoint {k + 1}: " + " and ".join(parts)
                )
            straights.append(max(rest, 0.0))

        # Build the pieces by walking along the path, each piece starting exactly where the
        # previous one ends, so that the joins hold by construction.
        drop = 1e-6 * scale
        pieces: list[Piece] = []
        x, y = wps[0]
        heading = math.atan2(legs[0][1], legs[0][0])
        run = 0.0
        for k in range(n - 1):
            run += straights[k]
            j = k + 1  # waypoint at the end of this leg
            if j == n - 1 or turns[j] != 0.0:
                if run > drop or (j == n - 1 and not pieces):
                    end = (x + run * math.cos(heading), y + run * math.sin(heading))
                    pieces.append(Segment((x, y), end))
                    x, y = end
                run = 0.0
            if j < n - 1 and turns[j] != 0.0:
                phi = turns[j]
                side = math.copysign(1.0, phi)
                center = (
                    x - side * radius * math.sin(heading),
                    y + side * radius * math.cos(heading),
                )
                arc = Arc(center, radius, heading - side * math.pi / 2.0, phi)
                ax, ay = arc.point(0.0)
                # Centre-and-angle form loses about radius * 1e-16 m: only matters for radii
                # of the order of 1e6 m and more.
                if math.hypot(ax - x, ay - y) > 0.5 * JOIN_POSITION_TOL:
                    raise InvalidParameter(
                        f"corner_radius {radius:g} is too large to round the corner at waypoint "
                        f"{j} to {JOIN_POSITION_TOL:g} m in floating point"
                    )
                pieces.append(arc)
                x, y = arc.point(arc.length)
                heading += phi
        return cls(pieces)

    @classmethod
    def from_pieces(
        cls,
        start: Sequence[float],
        heading: float,
        pieces: Sequence[tuple[float, float]],
    ) -> Path:
        """Pieces laid end to end from a start point and heading, each as (length, curvature).

        A piece of length L [m] and curvature c [1/m] is a straight segment for c = 0 and an arc
        of radius 1/|c| turning by c L [rad] otherwise (c > 0 left). Each piece starts where the
        previous one ends, with its heading, so the joins hold by construction. A turn beyond
        2 pi in one piece is refused: split it into several; so is a curvature gentler than
        :data:`MIN_CURVATURE`.
        """
        x, y = _as_point(start, "path start")
        h = float(heading)
        if not math.isfinite(h):
            raise InvalidParameter(f"path heading must be finite, got {heading!r}")
        if not pieces:
            raise InvalidParameter("a path needs at least one piece")
        built: list[Piece] = []
        for i, item in enumerate(pieces):
            length, curvature = (float(v) for v in item)
            if not (math.isfinite(length) and length > 0.0):
                raise InvalidParameter(f"piece {i}: length must be > 0 m, got {length!r}")
            if not math.isfinite(curvature):
                raise InvalidParameter(f"piece {i}: curvature must be finite, got {curvature!r}")
            piece: Piece
            if curvature != 0.0 and not abs(curvature) >= MIN_CURVATURE:
                raise InvalidParameter(
                    f"piece {i}: curvature {curvature!r} /m is too gentle to lay as an arc (its "
                    f"size must be 0 or at least {MIN_CURVATURE:g} /m, a radius of at most "
                    f"{1.0 / MIN_CURVATURE:g} m): give 0 for a straight piece"
                )
            if curvature == 0.0:
                piece = Segment((x, y), (x + length * math.cos(h), y + length * math.sin(h)))
            else:
                turn = curvature * length
                if abs(turn) > _TAU:
                    raise InvalidParameter(
                        f"piece {i} turns by {turn:.6g} rad, more than a full circle: split it"
                    )
                radius = 1.0 / abs(curvature)
                side = math.copysign(1.0, curvature)
                center = (x - side * radius * math.sin(h), y + side * radius * math.cos(h))
                piece = Arc(center, radius, h - side * math.pi / 2.0, turn)
                h += turn
            built.append(piece)
            x, y = piece.point(piece.length)
        return cls(built)

    # geometry ----------------------------------------------------------------------------------

    @property
    def pieces(self) -> tuple[Piece, ...]:
        """The pieces, in order."""
        return self._pieces

    @property
    def joints(self) -> tuple[float, ...]:
        """Arc lengths [m] where consecutive pieces meet (interior joints only, increasing)."""
        return self._joints

    @property
    def length(self) -> float:
        """Total arc length [m]."""
        return self._length

    @property
    def start(self) -> Point:
        """P(0) [m]."""
        return self._start

    @property
    def end(self) -> Point:
        """P(length) [m]."""
        return self._end

    def piece_index(self, s: float) -> int:
        """Index of the piece used at arc length s (the one starting there at a joint).

        Clamped to the first/last piece outside [0, length].
        """
        return max(0, min(len(self._pieces) - 1, bisect_right(self._s0, s) - 1))

    def _at(self, s: float) -> tuple[float, float, float, float]:
        """(x, y, theta_d, c) at arc length s, including the tangent extensions."""
        if s < 0.0:
            x0, y0 = self._start
            h = self._start_heading
            return (x0 + s * math.cos(h), y0 + s * math.sin(h), h, 0.0)
        if s > self._length:
            x1, y1 = self._end
            h = self._end_heading
            ds = s - self._length
            return (x1 + ds * math.cos(h), y1 + ds * math.sin(h), h, 0.0)
        i = bisect_right(self._s0, s) - 1
        if i < 0:  # s is nan
            i = 0
        u = s - self._s0[i]
        kind, a, b, c1, c2, h0, k, _ = self._eval[i]
        if kind == 0.0:
            return (a + u * c1, b + u * c2, h0, 0.0)
        phi = c2 + k * u
        return (a + c1 * math.cos(phi), b + c1 * math.sin(phi), h0 + k * u, k)

    def point(self, s: float) -> Point:
        """P(s) = (x, y) [m]; a straight tangent extension outside [0, length]."""
        x, y, _, _ = self._at(s)
        return (x, y)

    def heading(self, s: float) -> float:
        """Tangent angle theta_d(s) [rad], continuous (unwrapped) along the path.

        heading(0) is in (-pi, pi]; constant on the extensions outside [0, length].
        """
        return self._at(s)[2]

    def curvature(self, s: float) -> float:
        """c(s) [1/m]: 0 on segments, +-1/R on arcs, the starting piece's at a joint, 0 outside
        [0, length]."""
        return self._at(s)[3]

    def frenet(self, x: float, y: float, theta: float, s: float) -> FrenetErrors:
        """Frenet errors of the pose (x [m], y [m], theta [rad]) relative to the target P(s).

        [p, l]^T = R(theta_d)^T ((x, y) - P(s)), theta_tilde = wrap(theta - theta_d(s)) in
        (-pi, pi]; R(theta_d) is the rotation by theta_d = heading(s).
        """
        px, py, h, _ = self._at(s)
        ch, sh = math.cos(h), math.sin(h)
        dx, dy = x - px, y - py
        return FrenetErrors(ch * dx + sh * dy, -sh * dx + ch * dy, wrap_angle(theta - h))

    # projection --------------------------------------------------------------------------------

    def _closest_on_piece(
        self, i: int, x: float, y: float, lo: float, hi: float
    ) -> tuple[float, float]:
        """(squared distance [m^2], local u [m]) of the point of piece i nearest (x, y), u in
        [lo, hi]."""
        kind, a, b, c1, c2, _, k, _ = self._eval[i]
        if kind == 0.0:
            u = min(hi, max(lo, (x - a) * c1 + (y - b) * c2))
        else:
            # Arc: the nearest point of the full circle is along the ray from the centre; if it
            # is outside [lo, hi] the distance is smallest at one of the two ends.
            delta = math.copysign(1.0, k) * (math.atan2(y - b, x - a) - c2)
            u = c1 * (delta % _TAU)
            if not lo <= u <= hi:
                d_lo = self._dist2(i, lo, x, y)
                d_hi = self._dist2(i, hi, x, y)
                return (d_lo, lo) if d_lo <= d_hi else (d_hi, hi)
        return self._dist2(i, u, x, y), u

    def _dist2(self, i: int, u: float, x: float, y: float) -> float:
        """Squared distance [m^2] from (x, y) to piece i at local arc length u."""
        kind, a, b, c1, c2, _, k, _ = self._eval[i]
        if kind == 0.0:
            px, py = a + u * c1, b + u * c2
        else:
            phi = c2 + k * u
            px, py = a + c1 * math.cos(phi), b + c1 * math.sin(phi)
        return (x - px) ** 2 + (y - py) ** 2

    def project(
        self, x: float, y: float, s_hint: float | None = None, window: float = 1.0
    ) -> float:
        """Arc length s in [0, length] of the path point nearest (x, y) [m].

        Without a hint every piece is searched (ties go to the smallest s); a walk's initial s
        is :meth:`project_start`'s. With ``s_hint`` only s in [s_hint - window, s_hint + window] (clipped to
        [0, length]) is searched, which keeps a tick-to-tick projection on its own branch when
        the path comes back close to itself. ``window`` [m] defaults to 1 m.
        """
        if s_hint is None:
            lo_s, hi_s = 0.0, self._length
        else:
            if not (math.isfinite(s_hint) and window >= 0.0):
                raise InvalidParameter(
                    f"need a finite s_hint and window >= 0, got {s_hint!r}, {window!r}"
                )
            centre = min(self._length, max(0.0, s_hint))
            lo_s = max(0.0, centre - window)
            hi_s = min(self._length, centre + window)
        best_d2, best_s = math.inf, lo_s
        first = self.piece_index(lo_s)
        for i in range(first, len(self._pieces)):
            s0 = self._s0[i]
            if s0 > hi_s:
                break
            lo = max(0.0, lo_s - s0)
            hi = min(self._lengths[i], hi_s - s0)
            if lo > hi:
                continue
            d2, u = self._closest_on_piece(i, x, y, lo, hi)
            if d2 < best_d2:
                best_d2, best_s = d2, s0 + u
        return min(self._length, best_s)

    def project_start(self, x: float, y: float) -> float:
        """Arc length s in [0, length] at which a walk from (x, y) [m] starts: the path point
        nearest (x, y) among those the path reaches, followed from P(0), before it first goes
        farther from (x, y) than P(0) is (ties to the smallest s).

        A walk starts at the path's start, so its progress cannot begin past a stretch of path
        that leads away from the walker: on a path that comes back near its start (a loop), a
        walker just behind P(0) starts at s = 0, where :meth:`project` would put it near the
        end. Where the path only comes nearer, as along a straight to a walker beside its
        middle, the two agree.
        """
        reach2 = (x - self._start[0]) ** 2 + (y - self._start[1]) ** 2
        exit_s = self._length
        for i, (kind, a, b, c1, c2, _, k, _) in enumerate(self._eval):
            if kind == 0.0:  # |P - q|^2 = u^2 - 2 beta u + gamma, inside up to the larger root
                beta = (x - a) * c1 + (y - b) * c2
                gamma = (x - a) ** 2 + (y - b) ** 2
                u = beta + math.sqrt(max(0.0, beta * beta - gamma + reach2))
            else:  # |P - q|^2 = rho^2 + R^2 - 2 R rho cos(psi), psi = c2 + k u - angle of q
                rho = math.hypot(x - a, y - b)
                bound = (rho * rho + c1 * c1 - reach2) / (2.0 * c1 * rho) if rho else -math.inf
                # The whole circle within reach; -1 itself (P(0) the circle's farthest point
                # from q) rounds to either side, and a sliver beyond reach by less than 1e-9 of
                # the reach does not end the stretch.
                if bound <= -1.0 + 1e-9:
                    continue
                half = math.acos(min(1.0, bound))  # inside while |wrap(psi)| <= half
                psi = wrap_angle(c2 - math.atan2(y - b, x - a))
                toward = psi if k > 0.0 else -psi  # psi moves with the sign of k
                u = max(0.0, half - toward) / abs(k)
            if u < self._lengths[i]:
                exit_s = self._s0[i] + max(0.0, u)
                break
        return self.project(x, y, 0.5 * exit_s, 0.5 * exit_s)

    def __repr__(self) -> str:
        return f"Path(length={self._length:.6g} m, pieces={len(self._pieces)})"


def frenet_batch(
    paths: Sequence[Path], x: np.ndarray, y: np.ndarray, theta: np.ndarray, s: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:meth:`Path.frenet` and :meth:`Path.curvature` of N poses, each on its own path at its
    own target s: (p, l, theta_tilde, c), (N,) arrays equal to the scalar forms to the bit.

    The target point, heading and curvature are each path's own (per walker); the rotation and
    the wrap are the scalar operations on arrays (cos and sin from :mod:`~friwalk_mj.controllers.exact`,
    :func:`~friwalk_mj.controllers.angles.wrap_angles_exact` the scalar wrap).
    """
    at = [path._at(sk) for path, sk in zip(paths, s.tolist(), strict=True)]
    px, py, h, c = np.array(at, dtype=float).reshape(len(at), 4).T
    ch, sh = exact.cos(h), exact.sin(h)
    dx, dy = x - px, y - py
    return ch * dx + sh * dy, -sh * dx + ch * dy, wrap_angles_exact(theta - h), c
