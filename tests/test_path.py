"""Tests for controllers.path: pieces, the waypoint builder, Frenet errors and projection."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from friwalk_mj.controllers.angles import wrap_angle
from friwalk_mj.controllers.path import Arc, FrenetErrors, Path, Segment
from friwalk_mj.controllers.validation import InvalidParameter

PI = math.pi
EPS_JOINT = 1e-9


def l_path() -> Path:
    """Left 90 degree turn, R = 1: 3 m leg, quarter circle, 2 m leg."""
    return Path.from_waypoints([(0.0, 0.0), (4.0, 0.0), (4.0, 3.0)], 1.0)


def s_path() -> Path:
    """Left then right 90 degree turns, R = 1: legs 3, 2, 3 m and two quarter circles."""
    return Path.from_waypoints([(0.0, 0.0), (4.0, 0.0), (4.0, 4.0), (8.0, 4.0)], 1.0)


def dist(a, b) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1])


def assert_continuous_at_joints(path: Path) -> None:
    kmax = max(abs(pc.curvature) for pc in path.pieces)
    for j in path.joints:
        before, after = j - EPS_JOINT, j + EPS_JOINT
        assert dist(path.point(before), path.point(after)) <= 2 * EPS_JOINT * (1 + 1e-9) + 1e-12
        jump = abs(path.heading(after) - path.heading(before))
        assert jump <= 2 * EPS_JOINT * kmax + 1e-12


# ---------------------------------------------------------------------------------------------
# wrap_angle


@pytest.mark.parametrize(
    ("a", "expected"),
    [
        (0.0, 0.0),
        (PI, PI),
        (-PI, PI),
        (3 * PI, PI),
        (-3 * PI, PI),
        (PI + 0.1, -PI + 0.1),
        (-PI - 0.1, PI - 0.1),
        (2 * PI + 0.25, 0.25),
        (-7 * PI / 2, PI / 2),
        (1e-300, 1e-300),
    ],
)
def test_wrap_angle_scalar(a: float, expected: float) -> None:
    got = wrap_angle(a)
    assert isinstance(got, float)
    assert got == pytest.approx(expected, abs=1e-12)
    assert -PI < got <= PI


def test_wrap_angle_array_matches_scalar() -> None:
    a = np.array([-10.0, -PI, -1.0, 0.0, PI, 4.0, 3 * PI, 100.0])
    got = wrap_angle(a)
    assert got.shape == a.shape
    np.testing.assert_allclose(got, [wrap_angle(float(v)) for v in a], atol=1e-12)
    assert np.all((got > -PI) & (got <= PI))


# ---------------------------------------------------------------------------------------------
# pieces


def test_segment_geometry() -> None:
    seg = Segment((1.0, 2.0), (4.0, 6.0))
    assert seg.length == pytest.approx(5.0)
    assert seg.curvature == 0.0
    assert seg.heading(0.0) == pytest.approx(math.atan2(4.0, 3.0))
    assert seg.point(0.0) == pytest.approx((1.0, 2.0))
    assert seg.point(5.0) == pytest.approx((4.0, 6.0))
    assert seg.point(2.5) == pytest.approx((2.5, 4.0))


def test_arc_left_geometry() -> None:
    arc = Arc((0.0, 0.0), 2.0, 0.0, PI / 2)
    assert arc.length == pytest.approx(PI)
    assert arc.curvature == pytest.approx(0.5)
    assert arc.point(0.0) == pytest.approx((2.0, 0.0))
    assert arc.heading(0.0) == pytest.approx(PI / 2)
    assert arc.point(arc.length) == pytest.approx((0.0, 2.0), abs=1e-12)
    assert arc.heading(arc.length) == pytest.approx(PI)


def test_arc_right_geometry() -> None:
    arc = Arc((0.0, 0.0), 2.0, PI / 2, -PI / 2)
    assert arc.length == pytest.approx(PI)
    assert arc.curvature == pytest.approx(-0.5)
    assert arc.point(0.0) == pytest.approx((0.0, 2.0), abs=1e-12)
    assert arc.heading(0.0) == pytest.approx(0.0, abs=1e-12)
    assert arc.point(arc.length) == pytest.approx((2.0, 0.0), abs=1e-12)
    assert arc.heading(arc.length) == pytest.approx(-PI / 2)


@pytest.mark.parametrize(
    "make",
    [
        lambda: Arc((0.0, 0.0), 0.0, 0.0, 1.0),
        lambda: Arc((0.0, 0.0), -1.0, 0.0, 1.0),
        lambda: Arc((0.0, 0.0), 1.0, 0.0, 7.0),
        lambda: Arc((0.0, math.nan), 1.0, 0.0, 1.0),
        lambda: Segment((0.0, 0.0), (math.inf, 1.0)),
    ],
)
def test_invalid_piece_parameters(make) -> None:
    with pytest.raises(ValueError):
        make()


# ---------------------------------------------------------------------------------------------
# Path from explicit pieces


def test_path_from_pieces_matches_builder() -> None:
    pieces = [
        Segment((0.0, 0.0), (3.0, 0.0)),
        Arc((3.0, 1.0), 1.0, -PI / 2, PI / 2),
        Segment((4.0, 1.0), (4.0, 3.0)),
    ]
    path = Path(pieces)
    ref = l_path()
    assert path.length == pytest.approx(ref.length)
    for s in np.linspace(-1.0, ref.length + 1.0, 37):
        assert path.point(s) == pytest.approx(ref.point(s), abs=1e-12)
        assert path.heading(s) == pytest.approx(ref.heading(s), abs=1e-12)


def test_path_rejects_empty() -> None:
    with pytest.raises(ValueError, match="at least one piece"):
        Path([])


def test_path_rejects_gap() -> None:
    with pytest.raises(ValueError, match="piece 1"):
        Path([Segment((0.0, 0.0), (1.0, 0.0)), Segment((1.0, 1e-6), (2.0, 1e-6))])


def test_path_accepts_gap_within_tolerance() -> None:
    path = Path([Segment((0.0, 0.0), (1.0, 0.0)), Segment((1.0, 5e-10), (2.0, 5e-10))])
    assert path.length == pytest.approx(2.0)


def test_path_rejects_kink() -> None:
    with pytest.raises(ValueError, match=r"piece 2 .*heading"):
        Path(
            [
                Segment((0.0, 0.0), (3.0, 0.0)),
                Arc((3.0, 1.0), 1.0, -PI / 2, PI / 2),
                Segment((4.0, 1.0), (5.0, 2.0)),
            ]
        )


def test_path_heading_check_is_modulo_two_pi() -> None:
    # The arc's start heading is 2 pi off the segment's: the same direction, so it joins.
    arc = Arc((1.0, 1.0), 1.0, -PI / 2 + 2 * PI, PI / 2)
    path = Path([Segment((0.0, 0.0), (1.0, 0.0)), arc])
    assert path.heading(path.length) == pytest.approx(PI / 2)


def test_path_rejects_zero_length_piece() -> None:
    with pytest.raises(ValueError, match="piece 1"):
        Path([Segment((0.0, 0.0), (1.0, 0.0)), Segment((1.0, 0.0), (1.0, 0.0))])
    with pytest.raises(ValueError, match="piece 0"):
        Path([Arc((0.0, 0.0), 1.0, 0.0, 0.0)])


def test_path_rejects_non_piece() -> None:
    with pytest.raises(TypeError, match="piece 0"):
        Path([((0.0, 0.0), (1.0, 0.0))])  # type: ignore[list-item]


# ---------------------------------------------------------------------------------------------
# from_waypoints: geometry


def test_l_path_pieces_length_and_ends() -> None:
    path = l_path()
    assert [type(pc) for pc in path.pieces] == [Segment, Arc, Segment]
    assert path.length == pytest.approx(3.0 + PI / 2 + 2.0, abs=1e-12)
    assert path.joints == pytest.approx((3.0, 3.0 + PI / 2))
    assert path.start == pytest.approx((0.0, 0.0))
    assert path.end == pytest.approx((4.0, 3.0), abs=1e-12)
    assert path.point(0.0) == pytest.approx((0.0, 0.0))
    assert path.point(path.length) == pytest.approx((4.0, 3.0), abs=1e-12)
    assert path.heading(0.0) == pytest.approx(0.0)
    assert path.heading(path.length) == pytest.approx(PI / 2)
    # The arc is tangent to both legs at distance R tan(45 deg) = 1 from the corner.
    assert path.point(3.0) == pytest.approx((3.0, 0.0), abs=1e-12)
    assert path.point(3.0 + PI / 2) == pytest.approx((4.0, 1.0), abs=1e-12)
    assert path.point(3.0 + PI / 4) == pytest.approx((3.0 + math.sqrt(0.5), 1 - math.sqrt(0.5)))


def test_s_path_pieces_length_and_ends() -> None:
    path = s_path()
    assert [type(pc) for pc in path.pieces] == [Segment, Arc, Segment, Arc, Segment]
    assert path.length == pytest.approx(3.0 + 2.0 + 3.0 + PI, abs=1e-12)
    assert path.end == pytest.approx((8.0, 4.0), abs=1e-12)
    assert path.point(path.length) == pytest.approx((8.0, 4.0), abs=1e-12)
    assert path.heading(path.length) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize(("make", "radius"), [(l_path, 1.0), (s_path, 1.0)])
def test_curvature_per_piece(make, radius: float) -> None:
    path = make()
    bounds = (0.0, *path.joints, path.length)
    expected_signs = [0, 1, 0, -1, 0]
    for i, (a, b) in enumerate(itertools.pairwise(bounds)):
        for s in np.linspace(a, b, 7)[1:-1]:
            assert path.curvature(s) == pytest.approx(expected_signs[i] / radius)
            assert path.piece_index(s) == i


@pytest.mark.parametrize("make", [l_path, s_path])
def test_continuity_at_joints(make) -> None:
    path = make()
    assert len(path.joints) == len(path.pieces) - 1
    assert_continuous_at_joints(path)


def test_curvature_at_joint_is_the_starting_piece() -> None:
    path = s_path()
    j1, j2, j3, j4 = path.joints
    assert path.curvature(j1) == pytest.approx(1.0)
    assert path.curvature(j2) == 0.0
    assert path.curvature(j3) == pytest.approx(-1.0)
    assert path.curvature(j4) == 0.0
    assert path.curvature(0.0) == 0.0


def test_heading_is_unwrapped_around_a_loop() -> None:
    path = Path.from_waypoints([(0, 0), (4, 0), (4, 4), (0, 4), (0, 0.5)], 1.0)
    assert path.heading(path.length) == pytest.approx(3 * PI / 2)
    assert_continuous_at_joints(path)
    # The Frenet heading error is wrapped even so.
    x, y = path.point(path.length)
    assert path.frenet(x, y, -PI / 2, path.length).theta_tilde == pytest.approx(0.0, abs=1e-12)


def test_heading_at_start_is_wrapped() -> None:
    path = Path.from_waypoints([(0.0, 0.0), (-2.0, 0.0)], 1.0)
    assert path.heading(0.0) == pytest.approx(PI)
    assert path.point(1.0) == pytest.approx((-1.0, 0.0))


def test_collinear_interior_waypoints_make_no_arc() -> None:
    path = Path.from_waypoints([(0.0, 0.0), (1.0, 0.0), (3.0, 0.0)], 0.0)
    assert [type(pc) for pc in path.pieces] == [Segment]
    assert path.length == pytest.approx(3.0)
    assert path.joints == ()
    mixed = Path.from_waypoints([(0, 0), (1, 0), (2, 0), (2, 2)], 0.5)
    assert [type(pc) for pc in mixed.pieces] == [Segment, Arc, Segment]
    assert mixed.length == pytest.approx(1.5 + PI / 4 + 1.5)
    assert mixed.end == pytest.approx((2.0, 2.0), abs=1e-12)


def test_radius_that_exactly_fits_leaves_no_segment() -> None:
    path = Path.from_waypoints([(0, 0), (5, 0), (5, 1), (10, 1)], 0.5)
    assert [type(pc) for pc in path.pieces] == [Segment, Arc, Arc, Segment]
    assert path.length == pytest.approx(4.5 + PI / 2 + 4.5)
    assert path.end == pytest.approx((10.0, 1.0), abs=1e-12)
    assert_continuous_at_joints(path)


def test_extension_beyond_the_ends() -> None:
    path = l_path()
    assert path.point(-2.0) == pytest.approx((-2.0, 0.0))
    assert path.heading(-2.0) == pytest.approx(0.0)
    assert path.point(path.length + 1.5) == pytest.approx((4.0, 4.5))
    assert path.heading(path.length + 1.5) == pytest.approx(PI / 2)
    ends_on_arc = Path([Segment((0.0, 0.0), (1.0, 0.0)), Arc((1.0, 1.0), 1.0, -PI / 2, PI / 2)])
    L = ends_on_arc.length
    assert ends_on_arc.curvature(L) == pytest.approx(1.0)
    assert ends_on_arc.curvature(L + 1e-6) == 0.0
    assert ends_on_arc.point(L + 0.5) == pytest.approx((2.0, 1.5))
    assert ends_on_arc.heading(L + 0.5) == pytest.approx(PI / 2)
    starts_on_arc = Path([Arc((0.0, 1.0), 1.0, -PI / 2, -PI / 2)])  # right turn heading -x
    assert starts_on_arc.heading(0.0) == pytest.approx(PI)
    assert starts_on_arc.curvature(0.0) == pytest.approx(-1.0)
    assert starts_on_arc.curvature(-0.1) == 0.0
    assert starts_on_arc.point(-0.5) == pytest.approx((0.5, 0.0))
    assert starts_on_arc.heading(-0.5) == pytest.approx(PI)


# ---------------------------------------------------------------------------------------------
# from_waypoints: errors


@pytest.mark.parametrize("points", [[], [(0.0, 0.0)]])
def test_too_few_waypoints(points) -> None:
    with pytest.raises(ValueError, match="at least two waypoints"):
        Path.from_waypoints(points, 1.0)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_waypoint(bad: float) -> None:
    with pytest.raises(ValueError, match=r"waypoint 2 .*non-finite"):
        Path.from_waypoints([(0.0, 0.0), (1.0, 0.0), (bad, 1.0)], 0.2)


def test_malformed_waypoint() -> None:
    with pytest.raises(ValueError, match="waypoint 1 is not an"):
        Path.from_waypoints([(0.0, 0.0), (1.0, 2.0, 3.0)], 0.2)


def test_repeated_waypoint() -> None:
    with pytest.raises(ValueError, match="waypoint 2 coincides with waypoint 1"):
        Path.from_waypoints([(0.0, 0.0), (2.0, 0.0), (2.0, 0.0), (2.0, 3.0)], 0.5)


def test_reversal() -> None:
    with pytest.raises(ValueError, match=r"waypoint 2 reverses"):
        Path.from_waypoints([(0.0, 0.0), (2.0, 0.0), (2.0, 2.0), (2.0, 1.0)], 0.1)


@pytest.mark.parametrize("radius", [0.0, -1.0, math.nan, math.inf])
def test_bad_corner_radius(radius: float) -> None:
    with pytest.raises(ValueError, match=r"corner_radius .*waypoint 2"):
        Path.from_waypoints([(0.0, 0.0), (1.0, 0.0), (2.0, 0.0), (2.0, 2.0)], radius)


def test_radius_not_fitting_first_leg() -> None:
    with pytest.raises(ValueError, match=r"waypoint 0 to waypoint 1: corner at waypoint 1 needs 2"):
        Path.from_waypoints([(0.0, 0.0), (1.0, 0.0), (1.0, 5.0)], 2.0)


def test_radius_not_fitting_between_two_corners() -> None:
    # Each corner alone fits on the 1 m middle leg (0.6 m) but together they do not.
    pattern = r"waypoint 1 to waypoint 2: corner at waypoint 1 .* and corner at waypoint 2"
    with pytest.raises(ValueError, match=pattern):
        Path.from_waypoints([(0, 0), (5, 0), (5, 1), (10, 1)], 0.6)


def test_radius_not_fitting_last_leg() -> None:
    with pytest.raises(ValueError, match=r"waypoint 2 to waypoint 3: corner at waypoint 2"):
        Path.from_waypoints([(0, 0), (5, 0), (5, 5), (4.5, 5)], 1.0)


def test_radius_too_large_for_floating_point() -> None:
    points = [(0.0, 0.0), (1e3, 0.0), (2e3, 1e-3)]  # a 1e-6 rad turn: the arc fits geometrically
    with pytest.raises(ValueError, match=r"too large .*waypoint 1"):
        Path.from_waypoints(points, 1e8)
    assert Path.from_waypoints(points, 1e3).end == pytest.approx((2e3, 1e-3), abs=1e-9)


# ---------------------------------------------------------------------------------------------
# Frenet errors


def test_frenet_signs_and_rotation() -> None:
    path = Path([Segment((0.0, 0.0), (0.0, 5.0))])  # heading +pi/2
    err = path.frenet(-1.0, 2.5, PI / 2 + 0.3, 2.0)
    assert isinstance(err, FrenetErrors)
    assert err.p == pytest.approx(0.5)  # ahead of the target
    assert err.l == pytest.approx(1.0)  # -x is to the left when heading +y
    assert err.theta_tilde == pytest.approx(0.3)
    assert path.frenet(0.0, 2.0, -PI / 2, 2.0).theta_tilde == pytest.approx(PI)
    assert path.frenet(0.0, 2.0, 3 * PI / 2, 2.0).theta_tilde == pytest.approx(PI)


def test_frenet_on_arc_points_to_the_centre() -> None:
    path = l_path()
    s = 3.0 + PI / 4
    # Halfway between the arc and its centre (3, 1): on the left of a left turn.
    px, py = path.point(s)
    err = path.frenet((px + 3.0) / 2, (py + 1.0) / 2, PI / 4, s)
    assert err.p == pytest.approx(0.0, abs=1e-12)
    assert err.l == pytest.approx(0.5)
    assert err.theta_tilde == pytest.approx(0.0, abs=1e-12)


class Trajectory:
    """Smooth planar curve driven forwards: theta = direction of the velocity."""

    def __init__(self, rng: np.random.Generator, x0: float, y0: float, theta0: float) -> None:
        self.v0 = rng.uniform(0.3, 1.2)
        self.x0, self.y0, self.theta0 = x0, y0, theta0
        self.w = rng.uniform(0.5, 3.0, size=(2, 3))
        self.ph = rng.uniform(-PI, PI, size=(2, 3))
        # Keep the oscillating velocity below half of v0 so the speed never vanishes.
        amp_rate = rng.uniform(0.0, 1.0, size=(2, 3))
        amp_rate *= 0.5 * self.v0 / (np.sqrt(2.0) * amp_rate.sum(axis=1, keepdims=True) + 1e-12)
        self.a = amp_rate / self.w

    def _terms(self, t: float, order: int) -> np.ndarray:
        arg = self.w * t + self.ph
        if order == 0:
            return (self.a * (np.sin(arg) - np.sin(self.ph))).sum(axis=1)
        if order == 1:
            return (self.a * self.w * np.cos(arg)).sum(axis=1)
        return (-self.a * self.w**2 * np.sin(arg)).sum(axis=1)

    def pose(self, t: float) -> tuple[float, float, float]:
        ox, oy = self._terms(t, 0)
        dx, dy = self.velocity(t)
        return (
            self.x0 + self.v0 * math.cos(self.theta0) * t + ox,
            self.y0 + self.v0 * math.sin(self.theta0) * t + oy,
            math.atan2(dy, dx),
        )

    def velocity(self, t: float) -> tuple[float, float]:
        ox, oy = self._terms(t, 1)
        return (self.v0 * math.cos(self.theta0) + ox, self.v0 * math.sin(self.theta0) + oy)

    def v_omega(self, t: float) -> tuple[float, float]:
        dx, dy = self.velocity(t)
        ddx, ddy = self._terms(t, 2)
        return math.hypot(dx, dy), (dx * ddy - dy * ddx) / (dx * dx + dy * dy)


def _target_rate(path: Path, traj: Trajectory, k2: float, t: float, s: float) -> float:
    """s' = v cos(theta_tilde) + k2 p (docs/method.md, section 4)."""
    x, y, theta = traj.pose(t)
    v, _ = traj.v_omega(t)
    err = path.frenet(x, y, theta, s)
    return v * math.cos(err.theta_tilde) + k2 * err.p


def _rk4(path: Path, traj: Trajectory, k2: float, t: float, s: float, h: float) -> float:
    k_1 = _target_rate(path, traj, k2, t, s)
    k_2 = _target_rate(path, traj, k2, t + h / 2, s + h / 2 * k_1)
    k_3 = _target_rate(path, traj, k2, t + h / 2, s + h / 2 * k_2)
    k_4 = _target_rate(path, traj, k2, t + h, s + h * k_3)
    return s + h / 6 * (k_1 + 2 * k_2 + 2 * k_3 + k_4)


@pytest.mark.parametrize(
    ("where", "s_of", "expected_c"),
    [
        ("segment", lambda p: 1.5, 0.0),
        ("left arc", lambda p: p.joints[0] + PI / 4, 1.0),
        ("right arc", lambda p: p.joints[2] + PI / 4, -1.0),
        ("beyond the end", lambda p: p.length + 0.7, 0.0),
    ],
)
@pytest.mark.parametrize("seed", range(6))
def test_frenet_derivatives_match_finite_differences(where, s_of, expected_c, seed) -> None:
    path = s_path()
    rng = np.random.default_rng(seed)
    s0 = s_of(path)
    assert path.curvature(s0) == pytest.approx(expected_c), where
    px, py = path.point(s0)
    hd = path.heading(s0)
    p0, l0 = rng.uniform(-0.5, 0.5, size=2)
    x0 = px + math.cos(hd) * p0 - math.sin(hd) * l0
    y0 = py + math.sin(hd) * p0 + math.cos(hd) * l0
    traj = Trajectory(rng, x0, y0, hd + rng.uniform(-2.5, 2.5))
    k2 = rng.uniform(0.5, 3.0)

    h = 1e-4
    s_plus = _rk4(path, traj, k2, 0.0, s0, h)
    s_minus = _rk4(path, traj, k2, 0.0, s0, -h)
    e_plus = path.frenet(*traj.pose(h), s_plus)
    e_minus = path.frenet(*traj.pose(-h), s_minus)
    fd_p = (e_plus.p - e_minus.p) / (2 * h)
    fd_l = (e_plus.l - e_minus.l) / (2 * h)
    fd_th = wrap_angle(e_plus.theta_tilde - e_minus.theta_tilde) / (2 * h)

    e = path.frenet(*traj.pose(0.0), s0)
    v, omega = traj.v_omega(0.0)
    c = path.curvature(s0)
    s_dot = v * math.cos(e.theta_tilde) + k2 * e.p
    assert abs(s_dot) * h < 1e-3  # the target stays inside its piece
    p_dot = -s_dot * (1 - c * e.l) + v * math.cos(e.theta_tilde)
    l_dot = -c * s_dot * e.p + v * math.sin(e.theta_tilde)
    th_dot = omega - c * s_dot
    assert fd_p == pytest.approx(p_dot, abs=1e-6)
    assert fd_l == pytest.approx(l_dot, abs=1e-6)
    assert fd_th == pytest.approx(th_dot, abs=1e-6)


# ---------------------------------------------------------------------------------------------
# projection


def test_project_global_and_off_path() -> None:
    path = l_path()
    assert path.project(1.2, -0.7) == pytest.approx(1.2)
    assert path.project(3.5, 0.5) == pytest.approx(3.0 + PI / 4)  # on the ray from (3, 1)
    assert path.project(4.3, 2.0) == pytest.approx(3.0 + PI / 2 + 1.0)
    assert path.project(-3.0, 1.0) == 0.0
    assert path.project(9.0, 9.0) == pytest.approx(path.length)
    assert path.project(3.0, 1.0) == pytest.approx(3.0)  # the centre: every arc point ties


def test_project_with_hint_stays_on_its_branch() -> None:
    hairpin = Path.from_waypoints([(0.0, 0.0), (10.0, 0.0), (10.0, 1.0), (0.0, 1.0)], 0.5)
    x, y = 5.0, 0.4  # closer to the outgoing leg (s = 5) than to the return leg
    assert hairpin.project(x, y) == pytest.approx(5.0)
    s_return = hairpin.length - 5.0
    assert hairpin.project(x, y, s_hint=s_return + 0.3) == pytest.approx(s_return)
    assert hairpin.project(x, y, s_hint=4.5) == pytest.approx(5.0)
    with pytest.raises(ValueError):
        hairpin.project(x, y, s_hint=math.nan)


# ---------------------------------------------------------------------------------------------
# property-based: random waypoint lists


@st.composite
def waypoint_paths(draw, monotone: bool):
    """(waypoints, radius, analytic length); monotone: all leg headings within +-1.4 rad of a base
    direction, so the path is a graph over it and has no near self-approach."""
    n = draw(st.integers(2, 7))
    coord = st.floats(-20.0, 20.0, allow_nan=False)
    x, y = draw(coord), draw(coord)
    base = draw(st.floats(-PI, PI))
    if monotone:
        devs = draw(st.lists(st.floats(-1.4, 1.4), min_size=n - 1, max_size=n - 1))
        headings = [base + d for d in devs]
    else:
        turns = draw(st.lists(st.floats(-2.9, 2.9), min_size=n - 2, max_size=n - 2))
        headings = [base]
        for turn in turns:
            headings.append(headings[-1] + turn)
    lengths = draw(st.lists(st.floats(0.2, 10.0), min_size=n - 1, max_size=n - 1))
    points = [(x, y)]
    for h, length in zip(headings, lengths, strict=True):
        x, y = x + length * math.cos(h), y + length * math.sin(h)
        points.append((x, y))
    phis = [0.0] + [wrap_angle(b - a) for a, b in itertools.pairwise(headings)] + [0.0]
    tans = [math.tan(abs(phi) / 2) for phi in phis]
    r_max = min(
        (
            length / (tans[k] + tans[k + 1])
            for k, length in enumerate(lengths)
            if tans[k] + tans[k + 1]
        ),
        default=math.inf,
    )
    # Walker-scale radii: a nearly straight corner would otherwise allow radii of 1e12 m.
    radius = draw(st.floats(0.01, 1.0)) * min(r_max, 50.0)
    analytic = sum(lengths) + sum(
        radius * (abs(phi) - 2 * t) for phi, t in zip(phis, tans, strict=True)
    )
    return points, radius, analytic


@settings(max_examples=150, deadline=None)
@given(
    case=waypoint_paths(monotone=False),
    fs=st.floats(0.0, 1.0),
    h=st.floats(1e-3, 1.0),
)
def test_random_paths_are_continuous(case, fs: float, h: float) -> None:
    points, radius, analytic = case
    path = Path.from_waypoints(points, radius)
    scale = max(1.0, *(abs(c) for p in points for c in p))
    drift = len(points) * 1e-6 * scale  # leftover legs shorter than this may be dropped
    assert path.length == pytest.approx(analytic, abs=drift + 1e-9)
    assert dist(path.end, points[-1]) <= drift + 1e-9
    assert path.start == pytest.approx(points[0])

    kmax = max(abs(pc.curvature) for pc in path.pieces)
    s = -0.5 + fs * (path.length + 1.0)
    assert dist(path.point(s + h), path.point(s)) <= h * (1 + 1e-9)
    assert abs(path.heading(s + h) - path.heading(s)) <= h * kmax * (1 + 1e-9) + 1e-12
    assert_continuous_at_joints(path)

    s_in = fs * path.length
    s_proj = path.project(*path.point(s_in))
    assert 0.0 <= s_proj <= path.length
    assert dist(path.point(s_proj), path.point(s_in)) <= 1e-9 * scale


@settings(max_examples=150, deadline=None)
@given(case=waypoint_paths(monotone=True), fs=st.floats(0.0, 1.0))
def test_project_recovers_s(case, fs: float) -> None:
    points, radius, _ = case
    path = Path.from_waypoints(points, radius)
    s = fs * path.length
    x, y = path.point(s)
    assert path.project(x, y) == pytest.approx(s, abs=1e-9 * max(1.0, path.length))
    assert path.project(x, y, s_hint=s + 0.4) == pytest.approx(s, abs=1e-9 * max(1.0, path.length))


@pytest.mark.parametrize("curvature", [1e-20, -1e-9, 9.9e-6])
def test_an_arc_too_gentle_to_compute_is_refused(curvature: float) -> None:
    """Its centre would lie so far off that rounding moves its points (1e-20 /m put a point of
    a 1 m arc 6 km away; 1e-9 /m breaks the joins)."""
    with pytest.raises(InvalidParameter, match="too gentle to lay as an arc"):
        Path.from_pieces((0.0, 0.0), 0.0, [(1.0, 0.0), (3.0, curvature)])


def test_the_gentlest_arc_allowed_is_computed_to_rounding() -> None:
    bent = Path.from_pieces((3.0, -2.0), 0.0, [(1.0, 0.0), (30.0, 1e-5), (1.0, 0.0)])
    end = (4.0 + 1e5 * math.sin(30.0 * 1e-5), -2.0 + 1e5 * (1.0 - math.cos(30.0 * 1e-5)))
    assert bent.point(31.0) == pytest.approx(end, abs=1e-9)


def test_a_walk_starts_at_the_start_of_a_loop_not_at_its_end() -> None:
    loop = Path.from_pieces((0.0, 0.0), 0.0, [(2.0 * math.pi * 2.0, 0.5)])  # a circle of 2 m
    assert loop.project(-0.3, 0.0) > loop.length - 0.31  # the global nearest point: the end
    assert loop.project_start(-0.3, 0.0) == 0.0  # just behind the start: the walk is ahead
    assert loop.project_start(0.3, 0.0) == pytest.approx(2.0 * math.atan(0.3 / 2.0))
    assert loop.project_start(0.0, 0.0) == 0.0
    # On the line through P(0) and the centre, P(0) is the circle's farthest point: all of it
    # is within reach (rounding once put the start at s = 0).
    for y in (3.0, 5.0, 7.3, 10.0):
        assert loop.project_start(0.0, y) == pytest.approx(loop.length / 2), y
        half = Path.from_pieces((0.0, 0.0), 0.0, [(2.0 * math.pi, 0.5), (3.0, 0.0)])
        assert half.project_start(0.0, y) == pytest.approx(2.0 * math.pi), y
    straight = Path.from_pieces((0.0, 0.0), 0.0, [(10.0, 0.0)])
    assert straight.project_start(5.0, 3.0) == pytest.approx(5.0)  # beside the middle
    assert straight.project_start(-2.0, 1.0) == 0.0


@settings(max_examples=150, deadline=None)
@given(
    pieces=st.lists(
        st.tuples(
            st.floats(0.2, 6.0),
            st.one_of(st.just(0.0), st.floats(1e-5, 2.0), st.floats(-2.0, -1e-5)),
        ),
        min_size=1,
        max_size=5,
    ),
    heading=st.floats(-math.pi, math.pi),
    x=st.floats(-8.0, 8.0),
    y=st.floats(-8.0, 8.0),
)
def test_a_walk_starts_at_the_nearest_point_reached_before_the_path_leads_away(
    pieces, heading: float, x: float, y: float
) -> None:
    """project_start against a dense sampling of the path: the point it gives is within the
    stretch from P(0) where the path is no farther from (x, y) than P(0), and none of that
    stretch's samples is nearer."""
    pieces = [(length, c) if abs(c * length) <= 6.0 else (6.0 / abs(c), c) for length, c in pieces]
    path = Path.from_pieces((0.0, 0.0), heading, pieces)
    s = np.linspace(0.0, path.length, 4001)
    d = np.hypot(*(np.array([path.point(v) for v in s]) - (x, y)).T)
    away = np.flatnonzero(d > d[0] + 1e-9)
    reach = s[: away[0]] if len(away) else s
    start = path.project_start(x, y)
    step = path.length / 4000
    assert 0.0 <= start <= reach[-1] + step + 1e-9
    assert math.dist(path.point(start), (x, y)) <= d[: len(reach)].min() + 1e-9


def test_the_exact_array_wrap_is_the_scalar_wrap_of_each_element_to_the_bit() -> None:
    """wrap_angles_exact gives each element what wrap_angle gives its float, bit for bit, for
    small and large angles, the interval's ends, infinities and NaN (the array form of
    wrap_angle differs in the last bit far from zero)."""
    import math

    from friwalk_mj.controllers.angles import wrap_angle, wrap_angles_exact

    rng = np.random.default_rng(11)
    values = np.concatenate(
        [
            rng.normal(0.0, 2.0, 2000),
            rng.normal(0.0, 1e4, 2000),
            [math.pi, -math.pi, 3 * math.pi, -3 * math.pi, 0.0, -0.0, math.inf, math.nan],
        ]
    )
    got = wrap_angles_exact(values)
    expected = np.array([wrap_angle(float(v)) for v in values])
    assert np.array_equal(got, expected, equal_nan=True)
    assert np.array_equal(np.signbit(got), np.signbit(expected))
    finite = slice(0, 4000)  # why it exists: the array form differs on large angles
    assert not np.array_equal(wrap_angle(values[finite]), expected[finite])
