"""What the walker measures of slopes and slip, and what the guidance does with it.

- the accelerometer reads specific force, gravity's component included (``friwalk_mj.sensors``);
- the MuJoCo plant's contact slip truth (``GroundTruth.slip_left/right``);
- the paper controller adds gravity's torques to the thrust and releases a skidding walker.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from friwalk_mj.controllers.brakes import ViscousBrake
from friwalk_mj.controllers.guidance import GuidanceParams, PaperController
from friwalk_mj.controllers.interface import ControllerContext, Observation
from friwalk_mj.controllers.path import Path
from friwalk_mj.model import walker_params
from friwalk_mj.mujoco_plant import MujocoPlant
from friwalk_mj.plant import BrakeCommand, GroundTruth, HandleForces, Pose
from friwalk_mj.sensors import SensorParams, Sensors
from friwalk_mj.walker_spec import GRAVITY, WalkerSpec

DT = 0.01
EXACT = SensorParams(imu_accel_noise=0.0, imu_gyro_noise=0.0)


def _truth(
    t: float, theta: float, v: float = 0.0, omega: float = 0.0, lateral: float = 0.0
) -> GroundTruth:
    return GroundTruth(
        t, Pose(0.0, 0.0, theta), v, omega, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
        lateral_slip=lateral,
    )  # fmt: skip


@pytest.mark.parametrize("slope", [0.03, -0.08])
def test_accelerometer_reads_gravity_on_a_slope(slope: float) -> None:
    """At rest facing downhill (theta = 0, downhill is world +x) f_x = -g sin(slope); facing
    across the slope, to the left of downhill (theta = pi/2), f_y = +g sin(slope) (gravity
    pulls to the right of the walker, the specific force is its opposite); heading theta in
    general: (f_x, f_y) = -g sin(slope) (cos theta, -sin theta)."""
    gravity = WalkerSpec(slope=slope).gravity
    for theta in (0.0, math.pi / 2, 2.3):
        sensors = Sensors(EXACT, np.random.default_rng(0), DT, gravity)
        m = sensors.read(_truth(0.0, theta))
        m = sensors.read(_truth(DT, theta))
        g = GRAVITY * math.sin(slope)
        assert m.accel_x == pytest.approx(-g * math.cos(theta), abs=1e-12)
        assert m.accel_y == pytest.approx(g * math.sin(theta), abs=1e-12)


def test_accelerometer_reads_the_walkers_own_acceleration_on_a_level_floor() -> None:
    """Level floor, the period's means: f_x = (v_k - v_(k-1)) / dt - mean(omega u_y),
    f_y = (u_k - u_(k-1)) / dt + mean(omega v) (u_y the lateral slip)."""
    sensors = Sensors(EXACT, np.random.default_rng(0), DT)
    sensors.read(_truth(0.0, 0.0, v=0.5, omega=0.2, lateral=0.01))
    m = sensors.read(_truth(DT, 0.002, v=0.51, omega=0.4, lateral=0.02))
    assert m.accel_x == pytest.approx(1.0 - 0.5 * (0.2 * 0.01 + 0.4 * 0.02), rel=1e-9)
    assert m.accel_y == pytest.approx(1.0 + 0.5 * (0.2 * 0.5 + 0.4 * 0.51), rel=1e-9)


def test_the_leftward_axis_leaves_the_other_sensors_draws_as_they_were() -> None:
    """The sensors' stream is encoder left, encoder right, accelerometer, gyroscope, x, y,
    theta per read (the seeded contract): the same draws from a plain generator of the same
    seed, in that order, give the same readings; the leftward axis draws from its own."""
    p = SensorParams(pose_noise_xy=0.01, pose_noise_theta=0.01)
    sensors = Sensors(p, np.random.default_rng(7), DT)
    twin = np.random.default_rng(7)
    for k in range(5):
        m = sensors.read(_truth(k * DT, 0.0))
        u_l, u_r = twin.uniform(-p.encoder_noise, p.encoder_noise, 2)
        assert m.encoder_counts_left == math.floor(u_l / p.encoder_resolution + 0.5)
        assert m.encoder_counts_right == math.floor(u_r / p.encoder_resolution + 0.5)
        assert m.accel_x == twin.normal(0.0, p.imu_accel_noise)
        assert m.gyro_z == twin.normal(0.0, p.imu_gyro_noise)
        assert (m.x, m.y) == (twin.normal(0.0, 0.01), twin.normal(0.0, 0.01))
        assert m.theta == twin.normal(0.0, 0.01)
        assert m.accel_y != 0.0  # noisy, from its own generator


def test_contact_slip_is_zero_rolling_and_the_ground_speed_skidding(mujoco_log: list[str]) -> None:
    """MuJoCo: rolling freely on a dry floor the rear contacts move by at most a few mm/s (the
    soft contacts' creep); both wheels locked on a floor of friction 0.1 under a push that the
    locked wheels cannot hold, each contact slides at the walker's speed."""
    rolling = MujocoPlant(walker=WalkerSpec())
    rolling.reset(Pose(0.0, 0.0, 0.0))
    rolling.apply_handle_forces(HandleForces((8.0, 0.0), (8.0, 0.0)))
    for _ in range(150):
        rolling.advance(5)
    truth = rolling.truth()
    assert truth.v > 0.2
    assert max(truth.slip_left, truth.slip_right) < 0.003
    sliding = MujocoPlant(walker=WalkerSpec(floor_friction=0.1))
    sliding.reset(Pose(0.0, 0.0, 0.0))
    sliding.apply_handle_forces(HandleForces((30.0, 0.0), (30.0, 0.0)))
    sliding.set_brakes(BrakeCommand(hold=True))
    for _ in range(100):
        sliding.advance(5)
    truth = sliding.truth()
    assert truth.v > 0.2 and abs(truth.wheel_speed_left) < 0.05
    for slip in (truth.slip_left, truth.slip_right):
        assert slip == pytest.approx(truth.v, rel=0.05)
    assert not mujoco_log


def _controller() -> PaperController:
    walker = walker_params(WalkerSpec())
    path = Path.from_waypoints(((0.0, 0.0), (10.0, 0.0)), 1.0)
    context = ControllerContext(
        "paper", path, walker, ViscousBrake(b_max=walker.b_max), DT, 0.0175,
        np.random.default_rng(0), GuidanceParams(),
    )  # fmt: skip
    return PaperController(context)


def _observation(**changes: float | bool) -> Observation:
    """The walker 0.3 m left of a straight path, rolling at 0.5 m/s, pushed evenly."""
    w = 0.5 / 0.1
    obs = Observation(
        0.0, 1.0, 0.3, 0.0, w, w, 0.5, 0.5, 0.5, 0.0, 1.0, 0.3, 0.0, 0.0, 10.0
    )  # fmt: skip
    return obs._replace(**changes)


def test_guidance_works_against_the_person_and_gravity() -> None:
    """Gravity's torques add to the person's in the thrust the brakes work against: an
    observation whose torques are split between the person and gravity brakes as the same
    total pushed by the person alone."""
    split = _controller().step(_observation(tau_h_left=0.3, tau_g_left=0.2, tau_g_right=-0.1))
    whole = _controller().step(_observation(tau_h_left=0.5, tau_h_right=0.4))
    assert (split.level_left, split.level_right) == (whole.level_left, whole.level_right)
    person_only = _controller().step(_observation(tau_h_left=0.3))
    assert (person_only.level_left, person_only.level_right) != (
        whole.level_left,
        whole.level_right,
    )


def test_guidance_releases_a_skidding_walker() -> None:
    """Left of the path the guidance brakes the right wheel; the same tick with slip releases
    both brakes and the hold, and the next tick without slip brakes again."""
    controller = _controller()
    braking = controller.step(_observation())
    assert braking.level_right > 0.0
    released = controller.step(_observation(t=DT, slip=True))
    assert (released.level_left, released.level_right, released.hold) == (0.0, 0.0, False)
    assert released.diagnostics is not None and released.diagnostics["brake_difference"] < 0.0
    again = controller.step(_observation(t=2 * DT))
    assert again.level_right > 0.0


@pytest.mark.parametrize("plant", ["unicycle", "mujoco"])
def test_the_person_keeps_pace_on_a_slope_holding_the_walkers_weight(plant: str) -> None:
    """Uphill the person pushes the walker's weight along the slope, m g sin(slope), on top of
    the rolling resistance; downhill it holds it back: its speed is its flat-floor speed."""
    from friwalk_mj import scenarios
    from friwalk_mj.assembly import simulate

    flat = ["duration=12", "controller=none", f"plant={plant}", "initial_pose=[0,0,0]"]
    flat += ["path.waypoints=[[0,0],[30,0]]"]
    runs = {
        slope: simulate(
            scenarios.with_overrides(
                scenarios.get("paper-cooperative"), [*flat, f"walker.slope={slope}"]
            )
        )
        for slope in (-0.1, 0.0, 0.1)
    }
    mass = walker_params().m_body
    level = runs[0.0].series
    late = level["t"] > 5.0
    for slope in (-0.1, 0.1):
        s = runs[slope].series
        assert s["v"][late].mean() == pytest.approx(level["v"][late].mean(), abs=1e-3)
        extra = s["force_left"] + s["force_right"] - level["force_left"] - level["force_right"]
        pull = mass * GRAVITY * math.sin(slope)  # along +x, the walker's heading here
        assert extra[late].mean() == pytest.approx(-pull, rel=0.01)
