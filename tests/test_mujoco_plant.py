"""The MuJoCo walker behind the Plant protocol: frames, tiny physics, brakes, failure modes."""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest
from scipy.optimize import fsolve

from friwalk_mj import model as names
from friwalk_mj.controllers.brakes import BrakeModel, FrictionBrake, ViscousBrake
from friwalk_mj.controllers.walker import WalkerParams, handle_forces_to_wheel_torques
from friwalk_mj.model import physics_step
from friwalk_mj.models import WALKER_XML
from friwalk_mj.mujoco_plant import (
    ACTUATIONS,
    FrictionActuation,
    MujocoPlant,
    ViscousActuation,
)
from friwalk_mj.plant import BrakeCommand, HandleForces, PhysicsError, Plant, Pose
from friwalk_mj.walker_spec import WalkerSpec

STEPS_PER_PERIOD = 5  # 10 ms control period at the model's 2 ms step
PUSH = 5.0  # forward force per handle [N]: steady 0.5 m/s, well inside traction and tipping limits


@pytest.fixture
def plant() -> MujocoPlant:
    return MujocoPlant()


def roll(plant: MujocoPlant, seconds: float) -> None:
    for _ in range(round(seconds / (plant.physics_step * STEPS_PER_PERIOD))):
        plant.advance(STEPS_PER_PERIOD)


def push(plant: MujocoPlant, left: float = PUSH, right: float = PUSH) -> None:
    plant.apply_handle_forces(HandleForces((left, 0.0), (right, 0.0)))


def wheel_centre_slip(plant: MujocoPlant) -> list[float]:
    """1 - (wheel centre speed along body x) / (r * wheel speed), from MuJoCo directly."""
    plant.truth()  # brings the derived fields up to the current state
    m, d = plant.model, plant.data
    heading = d.xmat[m.body(names.CHASSIS_BODY).id].reshape(3, 3)[:, 0]
    slips = []
    for body, joint in (
        (names.REAR_WHEEL_BODY_LEFT, names.REAR_WHEEL_JOINT_LEFT),
        (names.REAR_WHEEL_BODY_RIGHT, names.REAR_WHEEL_JOINT_RIGHT),
    ):
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_XBODY, m.body(body).id, vel, 0)
        slips.append(
            1.0 - float(heading @ vel[3:]) / (plant.params.r * float(d.joint(joint).qvel[0]))
        )
    return slips


def _defaults(root: ET.Element) -> dict[str, dict[str, dict[str, str]]]:
    """MJCF default classes: class -> element tag -> attributes, parents' values inherited."""
    classes: dict[str, dict[str, dict[str, str]]] = {}

    def visit(node: ET.Element, inherited: dict[str, dict[str, str]]) -> None:
        own = {tag: dict(attrs) for tag, attrs in inherited.items()}
        for child in node:
            if child.tag != "default":
                own[child.tag] = {**own.get(child.tag, {}), **child.attrib}
        classes[node.get("class", "main")] = own
        for child in node:
            if child.tag == "default":
                visit(child, own)

    top = root.find("default")
    if top is not None:
        visit(top, {})
    return classes


def _mjcf_walker() -> dict[str, float]:
    """Walker parameters computed from the MJCF text alone, without compiling it.

    The declared masses (a body's ``<inertial>``, else its geoms' ``mass``, default classes
    resolved; a geom must declare its mass or have density 0), summed with their centres of
    mass (geom ``pos`` or ``fromto`` mid-point, body ``pos`` accumulated; no body is rotated):
    m_body and a. The rear wheel bodies' ``pos`` give d, the ``handle_left`` site gives
    handle_x, handle_y, the wheel ``<inertial>`` about the hinge axis (plus armature) J_w, and
    the classes r (geom size), b_w (joint damping) and b_max (damper kv).
    """
    root = ET.parse(WALKER_XML).getroot()
    classes = _defaults(root)
    chassis = next(b for b in root.iter("body") if b.get("name") == names.CHASSIS_BODY)
    out: dict[str, float] = {}

    def attr(element: ET.Element, key: str, cls: str) -> str | None:
        return element.get(key, classes[element.get("class", cls)].get(element.tag, {}).get(key))

    def vec(text: str | None) -> np.ndarray:
        return np.zeros(3) if text is None else np.array([float(v) for v in text.split()])

    total_mass, moment = 0.0, np.zeros(3)

    def visit(body: ET.Element, origin: np.ndarray, cls: str) -> None:
        nonlocal total_mass, moment
        assert body.get("quat") is None and body.get("euler") is None, body.get("name")
        cls = body.get("childclass", cls)
        inertial = body.find("inertial")
        if inertial is not None:
            mass = float(inertial.get("mass"))
            total_mass += mass
            moment = moment + mass * (origin + vec(inertial.get("pos")))
        else:
            for geom in body.findall("geom"):
                declared = attr(geom, "mass", cls)
                if declared is None:
                    assert float(attr(geom, "density", cls) or 1000.0) == 0.0, geom.attrib
                    continue
                if geom.get("fromto") is not None:
                    ends = vec(geom.get("fromto"))
                    centre = (ends[:3] + ends[3:]) / 2.0
                else:
                    centre = vec(geom.get("pos"))
                total_mass += float(declared)
                moment = moment + float(declared) * (origin + centre)
        for child in body.findall("body"):
            visit(child, origin + vec(child.get("pos")), cls)

    visit(chassis, np.zeros(3), "main")
    out["m_body"] = total_mass
    out["a"] = float(moment[0]) / total_mass
    wheels = {b.get("name"): b for b in chassis.iter("body")}
    left, right = wheels[names.REAR_WHEEL_BODY_LEFT], wheels[names.REAR_WHEEL_BODY_RIGHT]
    out["d"] = float(vec(left.get("pos"))[1] - vec(right.get("pos"))[1])
    site = next(s for s in chassis.iter("site") if s.get("name") == names.HANDLE_SITE_LEFT)
    out["handle_x"], out["handle_y"] = (float(v) for v in vec(site.get("pos"))[:2])
    joint, geom = left.find("joint"), left.find("geom")
    inertial = left.find("inertial")
    axis = vec(attr(joint, "axis", "main"))
    spin = vec(inertial.get("diaginertia"))
    out["J_w"] = float(spin @ axis**2) + float(attr(joint, "armature", "main") or 0.0)
    out["r"] = float(vec(attr(geom, "size", "main"))[0])
    out["b_w"] = float(attr(joint, "damping", "main"))
    damper = next(a for a in root.iter("damper") if a.get("name") == names.BRAKE_ACTUATOR_LEFT)
    out["b_max"] = float(attr(damper, "kv", "main"))
    return out


def test_is_a_plant_with_model_parameters(plant: MujocoPlant) -> None:
    """The parameters the plant reports against the MJCF's declared values (``_mjcf_walker``).

    Tolerances: 1e-12 relative for sums and ratios of the typed numbers (round-off only), 1e-12
    absolute for positions read through the settled home pose (pitch 2.3e-4 rad, undone by the
    chassis-frame transform up to round-off).
    """
    assert isinstance(plant, Plant)
    p, expected = plant.params, _mjcf_walker()
    assert expected["m_body"] == pytest.approx(9.23, rel=1e-12)  # models/README.md
    for field in ("m_body", "a", "J_w", "r", "b_w", "b_max"):
        assert getattr(p, field) == pytest.approx(expected[field], rel=1e-12), field
    for field in ("d", "handle_x", "handle_y"):
        assert getattr(p, field) == pytest.approx(expected[field], abs=1e-12), field
    assert plant.brake == ViscousBrake(b_max=expected["b_max"])
    assert plant.walker == WalkerSpec()
    assert plant.physics_step == physics_step() == 0.002
    assert round(0.01 / plant.physics_step) == STEPS_PER_PERIOD
    assert ACTUATIONS == {ViscousBrake: ViscousActuation, FrictionBrake: FrictionActuation}


def test_reset_places_the_walker_at_rest_at_the_pose(plant: MujocoPlant) -> None:
    push(plant)
    plant.set_brakes(BrakeCommand(0.5, 0.5, hold=True))
    roll(plant, 0.2)
    pose = Pose(1.5, -2.0, 2.5)
    plant.reset(pose)
    truth = plant.truth()
    assert truth.t == 0.0
    assert (truth.pose.x, truth.pose.y) == pytest.approx((pose.x, pose.y), abs=1e-12)
    assert truth.pose.theta == pytest.approx(pose.theta, abs=1e-12)
    assert truth.v == truth.omega == truth.tau_h_left == truth.tau_b_right == 0.0
    assert not plant.data.eq_active.any() and not plant.data.ctrl.any()
    roll(plant, 0.5)
    rested = plant.truth()
    assert math.dist((rested.pose.x, rested.pose.y), (pose.x, pose.y)) < 1e-6
    assert abs(rested.pose.theta - pose.theta) < 1e-6


def test_handle_torques_are_the_spec_map(plant: MujocoPlant) -> None:
    forces = HandleForces((3.0, 1.0), (-2.0, 0.5))
    plant.apply_handle_forces(forces)
    truth = plant.truth()
    expected = handle_forces_to_wheel_torques(forces.left, forces.right, plant.params)
    assert (truth.tau_h_left, truth.tau_h_right) == expected


def test_forward_push_rolls_straight_at_the_ideal_speed(plant: MujocoPlant) -> None:
    """Equal pushes on a mirror-symmetric walker: any drift is round-off, bounded at 1e-6.

    Ideal unicycle (docs/method.md 2.1, casters neglected), tau_h = r F per wheel:
    m v' = (tau_r + tau_l) / r = 2 F - 2 b_w v / r^2, so v(t) = v_ss (1 - exp(-t / tau)), v_ss = F r^2 / b_w,
    tau = m r^2 / (2 b_w). The caster wheels' spin inertia (about 1 % of m) is the difference.
    """
    theta = 0.7
    plant.reset(Pose(1.0, 2.0, theta))
    push(plant)
    p: WalkerParams = plant.params
    v_ss = PUSH * p.r**2 / p.b_w
    tau = p.m * p.r**2 / (2.0 * p.b_w)
    roll(plant, 1.0)
    truth = plant.truth()
    assert truth.v == pytest.approx(v_ss * (1.0 - math.exp(-truth.t / tau)), rel=0.01)
    roll(plant, 2.0)
    truth = plant.truth()
    along = (truth.pose.x - 1.0) * math.cos(theta) + (truth.pose.y - 2.0) * math.sin(theta)
    across = -(truth.pose.x - 1.0) * math.sin(theta) + (truth.pose.y - 2.0) * math.cos(theta)
    assert along > 1.0
    assert abs(across) < 1e-6
    assert abs(truth.pose.theta - theta) < 1e-6
    assert abs(truth.omega) < 1e-6 and abs(truth.lateral_slip) < 1e-6
    # Wheel angles are positive when rolling forward (hinge axis +y).
    assert truth.wheel_angle_left > 0.0 and truth.wheel_speed_right > 0.0
    assert truth.wheel_angle_left == pytest.approx(truth.wheel_angle_right, abs=1e-9)


def test_rear_wheels_roll_without_slip(plant: MujocoPlant) -> None:
    """Wheel-centre speed against r * wheel speed, rolling straight and in a braked turn.

    The residual (about -0.03 %) is the contact penetration: the rolling radius is r - 0.13 mm.
    """
    push(plant)
    roll(plant, 1.5)
    assert max(abs(s) for s in wheel_centre_slip(plant)) < 1e-3
    plant.set_brakes(BrakeCommand(1.0, 0.2))
    worst = 0.0
    for _ in range(100):
        plant.advance(STEPS_PER_PERIOD)
        worst = max(worst, *(abs(s) for s in wheel_centre_slip(plant)))
    assert worst < 3e-3  # transient peak on braking; steady values are below 5e-4
    assert max(abs(s) for s in wheel_centre_slip(plant)) < 1e-3
    truth = plant.truth()
    v = plant.params.r * (truth.wheel_speed_left + truth.wheel_speed_right) / 2.0
    omega = plant.params.r * (truth.wheel_speed_right - truth.wheel_speed_left) / plant.params.d
    assert truth.v == pytest.approx(v, rel=1e-3)
    assert truth.omega == pytest.approx(omega, rel=2e-3)


def test_damper_torque_is_minus_kv_ctrl_wheel_speed(plant: MujocoPlant) -> None:
    push(plant)
    roll(plant, 0.5)
    levels = (0.3, 0.8)
    plant.set_brakes(BrakeCommand(*levels))
    roll(plant, 0.3)
    truth = plant.truth()
    b_max = plant.params.b_max
    assert truth.wheel_speed_left > 1.0
    assert (truth.brake_level_left, truth.brake_level_right) == levels  # no lag: the command
    assert truth.tau_b_left == pytest.approx(-b_max * levels[0] * truth.wheel_speed_left, rel=1e-12)
    assert truth.tau_b_right == pytest.approx(
        -b_max * levels[1] * truth.wheel_speed_right, rel=1e-12
    )
    # MuJoCo's own damper, evaluated at the current state, gives the same torque.
    mujoco.mj_forward(plant.model, plant.data)
    brake = plant.model.actuator(names.BRAKE_ACTUATOR_LEFT).id
    assert float(plant.data.actuator_force[brake]) == pytest.approx(truth.tau_b_left, rel=1e-12)


def _ideal_steady_turn(p: WalkerParams, levels: tuple[float, float]) -> tuple[float, float]:
    """(v, omega) at rest of docs/method.md 2.1 with CoM offset: F + m_body a w^2 = 0, N - m_body a v w = 0."""

    def residual(x: np.ndarray) -> list[float]:
        v, w = x
        speed_l, speed_r = (v - w * p.d / 2) / p.r, (v + w * p.d / 2) / p.r
        tau_l = p.r * PUSH - (p.b_w + levels[0] * p.b_max) * speed_l
        tau_r = p.r * PUSH - (p.b_w + levels[1] * p.b_max) * speed_r
        force, moment = (tau_r + tau_l) / p.r, (tau_r - tau_l) * p.d / (2 * p.r)
        return [force + p.m_body * p.a * w * w, moment - p.m_body * p.a * v * w]

    v, w = fsolve(residual, [0.3, 0.3])
    return float(v), float(w)


def test_braking_the_left_wheel_turns_left_as_the_ideal_model(plant: MujocoPlant) -> None:
    """Steady braked turn against docs/method.md 2.1 with the CoM offset terms, within 5 %.

    The rest is caster side forces (the ideal model neglects them); mirror braking must give the
    mirror turn to round-off.
    """
    omegas = []
    for levels in ((1.0, 0.0), (0.0, 1.0)):
        plant.reset(Pose(0.0, 0.0, 0.0))
        push(plant)
        roll(plant, 1.0)
        plant.set_brakes(BrakeCommand(*levels))
        roll(plant, 3.0)
        truth = plant.truth()
        omegas.append(truth.omega)
        v_ideal, omega_ideal = _ideal_steady_turn(plant.params, levels)
        assert truth.v == pytest.approx(v_ideal, rel=0.05)
        assert truth.omega == pytest.approx(omega_ideal, rel=0.05)
    assert omegas[0] > 0.2
    assert omegas[1] == pytest.approx(-omegas[0], rel=1e-6)


def test_holding_brake_holds_against_a_push_and_releases(plant: MujocoPlant) -> None:
    """20 N forward at the handles on locked wheels: the walker creeps only by contact softness.

    Measured creep 0.16 mm/s (friction creep of the soft rear contacts at impratio 10); the
    bound is 0.5 mm/s. tau_b includes the lock's torque, which balances tau_h at rest.
    """
    plant.set_brakes(BrakeCommand(hold=True))
    push(plant, 10.0, 10.0)
    roll(plant, 0.5)
    start = plant.truth()
    roll(plant, 1.0)
    held = plant.truth()
    creep = math.dist((held.pose.x, held.pose.y), (start.pose.x, start.pose.y)) / (held.t - start.t)
    assert creep < 5e-4
    assert abs(held.wheel_speed_left) < 1e-6 and abs(held.wheel_speed_right) < 1e-6
    assert held.tau_b_left == pytest.approx(-held.tau_h_left, rel=0.01)
    assert held.tau_b_right == pytest.approx(-held.tau_h_right, rel=0.01)
    plant.set_brakes(BrakeCommand())
    roll(plant, 0.5)
    released = plant.truth()
    assert released.v > 0.3 and released.tau_b_left == 0.0


def test_holding_brake_stops_a_rolling_walker(plant: MujocoPlant) -> None:
    push(plant)
    roll(plant, 1.5)
    plant.set_brakes(BrakeCommand(hold=True))
    roll(plant, 0.3)
    truth = plant.truth()
    assert abs(truth.wheel_speed_left) < 1e-3 and abs(truth.wheel_speed_right) < 1e-3
    assert abs(truth.v) < 1e-3


def test_casters_realign_from_nearly_reversed(plant: MujocoPlant) -> None:
    data = plant.data
    data.joint(names.CASTER_SWIVEL_JOINT_LEFT).qpos[0] = 2.8
    data.joint(names.CASTER_SWIVEL_JOINT_RIGHT).qpos[0] = -2.8
    push(plant)
    roll(plant, 1.5)
    for joint in (names.CASTER_SWIVEL_JOINT_LEFT, names.CASTER_SWIVEL_JOINT_RIGHT):
        assert abs(float(data.joint(joint).qpos[0])) < 0.01
    assert abs(plant.truth().pose.theta) < 1e-6


@pytest.mark.parametrize("brake", [None, FrictionBrake(torque_max=0.5)])
def test_truth_does_not_perturb_the_simulation(brake: BrakeModel | None) -> None:
    """truth() refreshes derived fields only: the trajectory is bit-identical with or without it."""
    observed, blind = MujocoPlant(brake=brake), MujocoPlant(brake=brake)
    for run in (observed, blind):
        run.reset(Pose(0.3, -0.2, 0.4))
        push(run, 6.0, 4.0)
        run.set_brakes(BrakeCommand(0.2, 0.6))
    for _ in range(100):
        observed.advance(STEPS_PER_PERIOD)
        observed.truth()
        blind.advance(STEPS_PER_PERIOD)
    np.testing.assert_array_equal(observed.data.qpos, blind.data.qpos)
    np.testing.assert_array_equal(observed.data.qvel, blind.data.qvel)


def test_nan_force_raises_physics_error_naming_the_time(
    plant: MujocoPlant, mujoco_log: list[str]
) -> None:
    roll(plant, 0.1)
    plant.apply_handle_forces(HandleForces((math.nan, 0.0), (0.0, 0.0)))
    with pytest.raises(PhysicsError, match=r"t = 0\.1000 s.*mjWARN_BAD"):
        plant.advance(STEPS_PER_PERIOD)
    assert mujoco_log
    with pytest.raises(PhysicsError):  # stays failed until reset
        plant.advance(STEPS_PER_PERIOD)
    plant.reset(Pose(0.0, 0.0, 0.0))
    plant.advance(STEPS_PER_PERIOD)


def test_exploding_state_raises_physics_error(plant: MujocoPlant, mujoco_log: list[str]) -> None:
    roll(plant, 0.2)
    plant.data.joint(names.REAR_WHEEL_JOINT_LEFT).qvel[0] = 1e12
    with pytest.raises(PhysicsError, match=r"t = 0\.2000 s.*mjWARN_BADQVEL"):
        plant.advance(STEPS_PER_PERIOD)
    assert mujoco_log


def test_tipping_over_raises_physics_error(plant: MujocoPlant) -> None:
    """A 20 N pull at the handles exceeds the backward tip limit m g a / h = 16 N (README)."""
    plant.apply_handle_forces(HandleForces((-10.0, 0.0), (-10.0, 0.0)))
    with pytest.raises(PhysicsError, match="tipped over"):
        roll(plant, 3.0)
    plant.reset(Pose(0.0, 0.0, 0.0))
    plant.apply_handle_forces(HandleForces((-7.0, 0.0), (-7.0, 0.0)))
    roll(plant, 1.0)
    assert plant.truth().v < -0.3


def test_advance_rejects_non_positive_step_counts(plant: MujocoPlant) -> None:
    with pytest.raises(ValueError, match="n_steps"):
        plant.advance(0)


def test_the_rear_wheels_carry_the_static_share_of_the_weight_at_rest() -> None:
    """At rest on a level floor the rear wheels carry m g (L - a) / L, L the caster contacts'
    distance ahead of the rear axle and a the centre of mass's; the ideal plant has no
    contacts (NaN)."""
    from friwalk_mj.model import home_data, load_model
    from friwalk_mj.unicycle import UnicyclePlant
    from friwalk_mj.walker_spec import GRAVITY

    plant = MujocoPlant()
    plant.reset(Pose(0.0, 0.0, 0.0))
    plant.set_brakes(BrakeCommand(0.0, 0.0))
    plant.apply_handle_forces(HandleForces())
    plant.advance(50)  # 0.1 s at rest
    truth = plant.truth()
    model = load_model(WalkerSpec().scene, WalkerSpec())
    data = home_data(model)
    caster = data.geom_xpos[model.geom(names.CASTER_WHEEL_GEOM_LEFT).id][0]
    rear = data.geom_xpos[model.geom(names.REAR_WHEEL_GEOM_LEFT).id][0]
    com = data.subtree_com[model.body(names.CHASSIS_BODY).id][0]
    mass = float(model.body_subtreemass[model.body(names.CHASSIS_BODY).id])
    expected = mass * GRAVITY * (caster - com) / (caster - rear)
    assert truth.rear_load_left + truth.rear_load_right == pytest.approx(expected, rel=2e-3)
    assert truth.rear_load_left == pytest.approx(truth.rear_load_right, rel=1e-3)
    assert math.isnan(UnicyclePlant(plant.params, plant.physics_step).truth().rear_load_left)


@pytest.mark.parametrize(
    "walker",
    [WalkerSpec(), WalkerSpec(payload_mass=12.0, floor_friction=0.4, slope=0.08)],
)
def test_the_rear_load_sensors_are_the_sum_of_the_wheels_contact_normal_forces(
    walker: WalkerSpec,
) -> None:
    """rear_load_* (the touch sensors) equal, to the bit, the normal forces of every contact on
    each rear wheel geom (mj_contactForce's first row) at the start of the last step, over a
    drive that turns, brakes and pushes down hard on one handle (loads far from static)."""
    plant = MujocoPlant(walker=walker)
    plant.reset(Pose(0.0, 0.0, 0.3))
    rng = np.random.default_rng(7)
    geoms = [
        plant.model.geom(n).id for n in (names.REAR_WHEEL_GEOM_LEFT, names.REAR_WHEEL_GEOM_RIGHT)
    ]
    force = np.zeros(6)
    seen = set()
    for _ in range(120):
        plant.set_brakes(BrakeCommand(*rng.uniform(0.0, 1.0, 2)))
        left = (float(rng.uniform(-20, 40)), float(rng.uniform(-15, 15)))
        right = (float(rng.uniform(-20, 40)), float(rng.uniform(-15, 15)))
        plant.apply_handle_forces(HandleForces(left, right, down=float(rng.uniform(0, 80))))
        plant.advance(5)
        m, d = plant.model, plant.data
        loads = [0.0, 0.0]
        for i in range(d.ncon):
            for k, geom in enumerate(geoms):
                if geom in (d.contact[i].geom1, d.contact[i].geom2):
                    mujoco.mj_contactForce(m, d, i, force)
                    loads[k] += float(force[0])
        truth = plant.truth()
        assert (truth.rear_load_left, truth.rear_load_right) == (loads[0], loads[1])
        seen.add(round(loads[0] - loads[1]))
    assert len(seen) > 10  # the loads moved


def test_unbraked_rear_wheels_roll_below_and_slide_above_the_traction_limit(
    capsys: pytest.CaptureFixture[str], tmp_path
) -> None:
    """Hub damping needs b_w v / r^2 of traction per rear wheel, the push at handle height
    unloads them: v* = mu m g (L - a) r^2 / (2 b_w (L + mu h)) = 1.22 m/s (docs/fidelity.md,
    5c). The run says when its wheels slid for a tenth of it or more."""
    from friwalk_mj.cli import main

    straight = [
        "--set", "controller=none", "--set", "path.pieces=[{length=25.0}]",
        "--set", "person.disturbance_amplitude=0", "--set", "duration=8", "--no-record",
    ]  # fmt: skip
    fractions = {}
    for v_d in (1.0, 1.4):
        out = tmp_path / str(v_d)
        assert main(["run", "paper-cooperative", f"--set=person.gains.v_d={v_d}", *straight,
                     "--out", str(out)]) == 0  # fmt: skip
        printed = capsys.readouterr().out
        metrics = json.loads((out / "metrics.json").read_text())
        fractions[v_d] = metrics["rear_wheel_sliding_fraction"]
        assert ("note: a rear wheel slid" in printed) == (fractions[v_d] >= 0.1)
    assert fractions[1.0] == 0.0
    assert fractions[1.4] > 0.5
