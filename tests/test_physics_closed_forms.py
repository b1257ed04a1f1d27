"""The MuJoCo walker against closed-form physics (models/README.md, "Checked against closed forms").

Each test compares a measured figure with its closed form within a tolerance derived from what
MuJoCo does differently from the ideal physics, term by term, never fitted:

- integrator: ``implicitfast`` treats the joint damping implicitly, so an exponential decay of
  time constant tau is integrated with a relative rate error of at most h / (2 tau) (the implicit
  Euler one; explicit Euler errs by the same amount the other way); forces are evaluated at the
  start of each step, so a body-frame handle force is off in direction by at most omega h;
- contact softness: a sphere on the floor penetrates by delta (read at the home keyframe) and
  MuJoCo puts the contact point midway, so the wheel rolls, and its contact force acts, on the
  lever r - delta / 2; a friction row carrying a steady force f slips at c f with
  c = R / b = (1 - d) / d * invweight / (impratio * b), b = 2 / (d_max * timeconst)
  (the solver's regulariser R and reference damping b; solref/solimp of the wheel-floor pair,
  which MuJoCo averages over the two geoms);
- rotating contacts: MuJoCo's forward dynamics omits the contact Jacobian's rate J'q' (MuJoCo
  documentation, Computation chapter, "the term remains omitted" for contacts), so a contact
  point turning at yaw rate omega while its wheel rolls at speed v settles at a sideways slip
  v omega / b: a side-slip angle omega / b;
- casters: the ideal model lumps their masses into the chassis and neglects their wheels' spin
  inertia and their contact forces; the tests add what they can compute and say what is left.

Tiny inline MJCF models isolate one feature (a wheel on a plane with damping, armature and a
damper; a box on a slope) beside the full walker (``models/scene.xml``).
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import mujoco
import numpy as np
import pytest
from scipy.optimize import fsolve

from friwalk_mj import model as names
from friwalk_mj.controllers.brakes import FrictionBrake, ViscousBrake
from friwalk_mj.controllers.walker import WalkerParams
from friwalk_mj.model import home_data, load_model, physics_step, tip_over_angle, walker_params
from friwalk_mj.mujoco_plant import MujocoPlant
from friwalk_mj.plant import BrakeCommand, HandleForces, PhysicsError, Plant, Pose
from friwalk_mj.unicycle import UnicyclePlant
from friwalk_mj.walker_spec import GRAVITY, WalkerSpec

TICK = 5  # physics steps per 10 ms control period
SOLVER_RTOL = 1e-6  # MuJoCo's Newton solver and the transient left after the settling times below

# ------------------------------------------------------------------------------ tiny models

WHEEL_ON_A_PLANE = """
<mujoco model="wheel on a plane">
  <option integrator="implicitfast" cone="elliptic" impratio="10" timestep="0.002"/>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 0.05" solref="0.005 1"/>
    <body name="carriage" pos="0 0 {r}">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="z" type="slide" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="{carriage}" diaginertia="0.01 0.01 0.01"/>
      <body name="wheel">
        <joint name="spin" axis="0 1 0" damping="{b_w}" armature="{armature}"/>
        <inertial pos="0 0 0" mass="{m_w}" diaginertia="0.0013 {i_w} 0.0013"/>
        <geom name="tyre" type="sphere" size="{r}" condim="3" friction="1" solref="0.005 1"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <damper name="brake" joint="spin" kv="{b_max}" ctrlrange="0 1"/>
    <motor name="drive" joint="spin" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
"""
# A carriage on x and z slides carrying one rear wheel of the walker (values as friwalk.xml),
# with an armature the walker does not have, so that the closed form has to count it.
WHEEL = {
    "r": 0.1,
    "carriage": 4.0,
    "m_w": 0.5,
    "i_w": 0.0025,
    "b_w": 0.1,
    "b_max": 0.1,
    "armature": 0.001,
}

BOX_ON_A_SLOPE = """
<mujoco model="box on a slope">
  <option integrator="implicitfast" cone="elliptic" impratio="10" timestep="0.002"/>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 0.05" friction="{mu}" solref="0.005 1"/>
    <body name="box" pos="0 0 0.05">
      <freejoint/>
      <geom type="box" size="0.1 0.1 0.05" mass="1" friction="{mu}" solref="0.005 1"/>
    </body>
  </worldbody>
</mujoco>
"""


def _check(what: str, closed: float, measured: float, low: float, high: float) -> None:
    """Assert low <= measured <= high and print the line (``pytest -s`` shows the table of
    models/README.md, "Checked against closed forms")."""
    print(
        f"\n{what}: closed form {closed:.6g}, measured {measured:.6g} "
        f"({measured / closed - 1.0:+.4%}), allowed [{low:.6g}, {high:.6g}]"
        f" ({low / closed - 1.0:+.4%} .. {high / closed - 1.0:+.4%})"
    )
    assert low <= measured <= high, what


def _band(what: str, closed: float, measured: float, rel: float) -> None:
    """_check with closed (1 -+ rel)."""
    _check(what, closed, measured, closed * (1.0 - rel), closed * (1.0 + rel))


def _no_warnings(data: mujoco.MjData) -> None:
    assert not data.warning.number.any(), "MuJoCo raised warnings"


# ------------------------------------------------------------------- contact and geometry


def _geom(model: mujoco.MjModel, name: str) -> int:
    return int(model.geom(name).id)


def _wheel_floor_pair(model: mujoco.MjModel, geom: int) -> tuple[float, float, float]:
    """(timeconst, d_min, d_max) of a wheel-floor contact, mixed from the two geoms' solref and
    solimp as MuJoCo mixes them (modeling chapter, "solref, solimp" mixing): an arithmetic
    average, weighted by the per-geom solmix up to MuJoCo 4.0; MuJoCo 4.1 removed the weights
    and averages equally under its default option/solmix="average"."""
    floor = _geom(model, names.FLOOR_GEOM)
    assert model.geom_priority[geom] == model.geom_priority[floor], "a priority picks one geom"
    if hasattr(model, "geom_solmix"):
        w1, w2 = float(model.geom_solmix[geom]), float(model.geom_solmix[floor])
    else:
        assert model.opt.solmix == mujoco.mjtSolMix.mjSOLMIX_AVERAGE, (
            "series mixing has no closed form here"
        )
        w1 = w2 = 1.0
    assert model.geom_solref[geom][0] > 0 and model.geom_solref[floor][0] > 0, (
        "direct solref mixes by minimum"
    )
    mix = (w1 * model.geom_solref[geom] + w2 * model.geom_solref[floor]) / (w1 + w2)
    imp = (w1 * model.geom_solimp[geom] + w2 * model.geom_solimp[floor]) / (w1 + w2)
    return float(mix[0]), float(imp[0]), float(imp[1])


def _reference_damping(model: mujoco.MjModel, geom: int) -> float:
    """b = 2 / (d_max timeconst) of the contact's friction rows [1/s]."""
    timeconst, _, d_max = _wheel_floor_pair(model, geom)
    return 2.0 / (d_max * timeconst)


def _creep_per_newton(model: mujoco.MjModel, geom: int) -> float:
    """c = R / b: steady slip of the contact's friction rows per newton [m/s/N].

    R = (1 - d) / d * invweight0 / impratio (elliptic cone), bounded with d = d_min (the
    impedance of a friction row lies in [d_min, d_max])."""
    _, d_min, _ = _wheel_floor_pair(model, geom)
    body = int(model.geom_bodyid[geom])
    r_t = (1.0 - d_min) / d_min * float(model.body_invweight0[body, 0]) / model.opt.impratio
    return r_t / _reference_damping(model, geom)


def _dof_friction_creep(model: mujoco.MjModel, joint: str, torque: float) -> float:
    """Speed at which a joint held by its frictionloss creeps under ``torque`` [rad/s]:
    R_f torque / b_f, R_f = (1 - d) / d invweight0 (d = d_min of solimpfriction),
    b_f = 2 / (d_max timeconst) (solreffriction)."""
    dof = model.jnt_dofadr[model.joint(joint).id]
    d_min, d_max = float(model.dof_solimp[dof, 0]), float(model.dof_solimp[dof, 1])
    regulariser = (1.0 - d_min) / d_min * float(model.dof_invweight0[dof])
    return regulariser * torque * d_max * float(model.dof_solref[dof, 0]) / 2.0


def _contacts(
    model: mujoco.MjModel, data: mujoco.MjData
) -> Iterator[tuple[str, float, np.ndarray, np.ndarray]]:
    """(geom touching the floor, penetration [m], world force of the floor on it [N], contact
    point [m]) for each contact; derived fields must be current."""
    floor = _geom(model, names.FLOOR_GEOM)
    for i in range(data.ncon):
        contact = data.contact[i]
        local = np.zeros(6)
        mujoco.mj_contactForce(model, data, i, local)
        world = contact.frame.reshape(3, 3).T @ local[:3]  # on geom[1], normal from geom[0]
        first, second = int(contact.geom[0]), int(contact.geom[1])
        geom, force = (second, world) if first == floor else (first, -world)
        yield model.geom(geom).name, -float(contact.dist), force, contact.pos.copy()


def _penetrations(model: mujoco.MjModel, data: mujoco.MjData) -> dict[str, float]:
    """Contact penetration of each geom touching the floor [m] (derived fields current)."""
    return {name: depth for name, depth, _, _ in _contacts(model, data)}


CASTERS = (names.CASTER_WHEEL_GEOM_LEFT, names.CASTER_WHEEL_GEOM_RIGHT)


def _caster_load(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """Normal force on the two casters [N] at the current state."""
    mujoco.mj_forward(model, data)
    return sum(float(f[2]) for name, _, f, _ in _contacts(model, data) if name in CASTERS)


def _caster_wrench(plant: MujocoPlant) -> tuple[float, float]:
    """Horizontal contact forces on the casters as (force along the heading [N], yaw moment
    about the axle mid-point [N m]), in the walker's yaw frame (pitch and roll left out)."""
    m, d = plant.model, plant.data
    mujoco.mj_forward(m, d)
    chassis = m.body(names.CHASSIS_BODY).id
    rot = d.xmat[chassis].reshape(3, 3)
    heading = math.atan2(rot[1, 0], rot[0, 0])
    c, s = math.cos(heading), math.sin(heading)
    to_yaw = np.array([[c, s], [-s, c]])
    force = moment = 0.0
    for name, _, world, point in _contacts(m, d):
        if name in CASTERS:
            f = to_yaw @ world[:2]
            arm = to_yaw @ (point[:2] - d.xpos[chassis][:2])
            force += float(f[0])
            moment += float(arm[0] * f[1] - arm[1] * f[0])
    return force, moment


def _caster_spin_mass(model: mujoco.MjModel) -> float:
    """Translational inertia of the caster wheels' spin: sum (I_spin + armature) / r_c^2 [kg]."""
    extra = 0.0
    for joint, geom in (
        (names.CASTER_WHEEL_JOINT_LEFT, names.CASTER_WHEEL_GEOM_LEFT),
        (names.CASTER_WHEEL_JOINT_RIGHT, names.CASTER_WHEEL_GEOM_RIGHT),
    ):
        j = model.joint(joint).id
        spin = float(model.body_inertia[model.jnt_bodyid[j], 1]) + float(
            model.dof_armature[model.jnt_dofadr[j]]
        )
        extra += spin / float(model.geom(geom).size[0]) ** 2
    return extra


def _caster_drag(model: mujoco.MjModel) -> float:
    """Viscous drag of the two caster wheels' hinge damping, sum b_c / r_c^2 [N s/m]."""
    drag = 0.0
    for joint, geom in (
        (names.CASTER_WHEEL_JOINT_LEFT, names.CASTER_WHEEL_GEOM_LEFT),
        (names.CASTER_WHEEL_JOINT_RIGHT, names.CASTER_WHEEL_GEOM_RIGHT),
    ):
        dof = model.jnt_dofadr[model.joint(joint).id]
        drag += float(model.dof_damping[dof]) / float(model.geom(geom).size[0]) ** 2
    return drag


def _walker_geometry(model: mujoco.MjModel) -> dict[str, float]:
    """At home: CoM height h above the floor, caster contact distance L ahead of the rear contacts,
    handle height H, the rear and caster penetrations, the caster load N_c [m, N]."""
    data = home_data(model)
    chassis = model.body(names.CHASSIS_BODY).id
    depth = _penetrations(model, data)
    return {
        "h": float(data.subtree_com[chassis][2]),
        "L": float(
            data.geom_xpos[_geom(model, names.CASTER_WHEEL_GEOM_LEFT)][0] - data.xpos[chassis][0]
        ),
        "H": float(data.site_xpos[model.site(names.HANDLE_SITE_LEFT).id][2]),
        "hub": float(data.xpos[chassis][2]),
        "delta_rear": depth[names.REAR_WHEEL_GEOM_LEFT],
        "delta_caster": depth[names.CASTER_WHEEL_GEOM_LEFT],
        "N_c": _caster_load(model, data),
    }


def _pitch_bound(model: mujoco.MjModel, p: WalkerParams, geometry: dict[str, float]) -> float:
    """Largest chassis pitch the soft contacts allow [rad]: the caster penetration at home plus
    the rear one with the whole weight on the rear wheels (penetration proportional to load: the
    normal row's static balance R f = k r with R and k fixed by solref/solimp), over L."""
    rear_load = p.m_body * GRAVITY - geometry["N_c"]
    worst_rear = geometry["delta_rear"] * p.m_body * GRAVITY / rear_load
    return (geometry["delta_caster"] + worst_rear) / geometry["L"]


def _chassis_pitch(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """Pitch of the chassis about its y axis, nose down positive [rad] (derived fields current)."""
    rot = data.xmat[model.body(names.CHASSIS_BODY).id].reshape(3, 3)
    return math.atan2(-rot[2, 0], rot[0, 0])


def _tilt(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """Angle of the chassis z axis from the vertical [rad] (derived fields current)."""
    rot = data.xmat[model.body(names.CHASSIS_BODY).id].reshape(3, 3)
    return math.acos(max(-1.0, min(1.0, float(rot[2, 2]))))


def walker_params_from(model: mujoco.MjModel) -> WalkerParams:
    """The packaged walker's parameters (the closed forms' inputs), checked to be ``model``'s."""
    p = walker_params()
    chassis = model.body(names.CHASSIS_BODY).id
    assert p.m_body == pytest.approx(float(model.body_subtreemass[chassis]), rel=1e-12)
    return p


def _step_watching_tilt(model: mujoco.MjModel, data: mujoco.MjData, seconds: float) -> float:
    """Step ``seconds`` (10 steps at a time) and return the largest chassis tilt seen [rad]."""
    worst = 0.0
    for _ in range(round(seconds / (10 * model.opt.timestep))):
        mujoco.mj_step(model, data, nstep=10)
        worst = max(worst, _tilt(model, data))
    mujoco.mj_forward(model, data)
    _no_warnings(data)
    return worst


def _lock_rear_wheels(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Engage the viscous model's holding locks at the current wheel angles (zero at home)."""
    for hold in (names.HOLD_EQUALITY_LEFT, names.HOLD_EQUALITY_RIGHT):
        data.eq_active[model.equality(hold).id] = 1


# ------------------------------------------------------------------------------ the plants


def _roll(plant: Plant, seconds: float, steps: int = TICK) -> None:
    """Advance ``seconds`` in calls of ``steps`` physics steps (1: the handle forces are
    re-aimed with the chassis every step)."""
    for _ in range(round(seconds / (plant.physics_step * steps))):
        plant.advance(steps)


def _push(plant: Plant, left: float, right: float | None = None) -> None:
    right = left if right is None else right
    plant.apply_handle_forces(HandleForces((left, 0.0), (right, 0.0)))


def _steady_turn(
    p: WalkerParams,
    push: float,
    levels: tuple[float, float],
    force: float = 0.0,
    moment: float = 0.0,
) -> tuple[float, float]:
    """(v, omega) at rest of docs/method.md 2.1 with the CoM offset, both handles pushed by
    ``push`` [N] (tau^h = r push per wheel), viscous brakes at ``levels``, and an extra body-x
    ``force`` [N] and yaw ``moment`` about the axle mid-point [N m]:
    F + m_body a omega^2 + force = 0, N - m_body a v omega + moment = 0."""

    def residual(x: np.ndarray) -> list[float]:
        v, w = float(x[0]), float(x[1])
        speed_l, speed_r = (v - w * p.d / 2) / p.r, (v + w * p.d / 2) / p.r
        tau_l = p.r * push - (p.b_w + levels[0] * p.b_max) * speed_l
        tau_r = p.r * push - (p.b_w + levels[1] * p.b_max) * speed_r
        return [
            (tau_r + tau_l) / p.r + p.m_body * p.a * w * w + force,
            (tau_r - tau_l) * p.d / (2 * p.r) - p.m_body * p.a * v * w + moment,
        ]

    v, w = fsolve(residual, [0.3, 0.3], xtol=1e-12)
    return float(v), float(w)


# ========================================================================= 1. coast-down


def test_coast_down_of_a_wheel_on_a_plane_counts_damping_and_armature() -> None:
    """v(t) = v0 exp(-t / tau), tau = ((M + m_w) r^2 + I_w + A) / b_w for a wheel on a carriage.

    Tolerance on the decay rate, derived: the integrator, h / (2 tau) (implicit damping); the
    rolling radius, delta / r (damping force and wheel inertia both go with 1 / (r - delta/2)^2,
    delta the penetration at rest). Measured -0.17 %, bound 0.22 %; leaving the armature out of
    the closed form is 2 % off, so the tolerance resolves it.
    """
    w = WHEEL
    model = mujoco.MjModel.from_xml_string(WHEEL_ON_A_PLANE.format(**w))
    data = mujoco.MjData(model)
    h = model.opt.timestep
    mujoco.mj_step(model, data, nstep=round(1.0 / h))  # settle onto the floor
    delta = _penetrations(model, data)["tyre"]
    v0 = 0.5
    data.qvel[0], data.qvel[2] = v0, v0 / w["r"]
    mujoco.mj_step(model, data, nstep=round(0.1 / h))
    t0, v_start = data.time, float(data.qvel[0])
    mujoco.mj_step(model, data, nstep=round(1.0 / h))
    rate = math.log(v_start / float(data.qvel[0])) / (data.time - t0)
    _no_warnings(data)

    inertia = (w["carriage"] + w["m_w"]) * w["r"] ** 2 + w["i_w"] + w["armature"]
    tau = inertia / w["b_w"]
    tol = h / (2 * tau) + delta / w["r"]
    _band("coast-down rate, wheel on a plane [1/s]", 1.0 / tau, rate, tol)
    without_armature = w["b_w"] / (inertia - w["armature"])
    assert abs(rate / without_armature - 1.0) > tol


def test_coast_down_of_the_walker_is_rolling_resistance_over_its_inertia() -> None:
    """Released from a push, the walker coasts at v' = -(2 b_w / r^2 + D_c) v / m_c with
    m_c = m_body + 2 J_w / r^2 + sum (I_c + A_c) / r_c^2 (casters' spin included) and D_c the
    casters' hinge damping (zero here); rolling friction in the contacts is zero (condim 3).

    Tolerance on the rate, derived: integrator h / (2 tau); rolling radius delta_rear / r (the
    rear penetration at home; the casters' share of the inertia is 1 %); contact creep: the
    rear contacts carry f = b_w v / r^2 and slip at c f, so the wheels turn slower by
    s = c b_w / r^2. Measured +0.008 %, bound 0.35 %. The ideal plant's m leaves out the
    casters' spin (1 %), outside the bound: the ideal plant itself coasts at exactly its own
    2 b_w / (m r^2) (RK4, 1e-9).
    """
    mj = MujocoPlant()
    model, p = mj.model, walker_params()  # the MJCF as written, not the plant's report
    touching = [_geom(model, g) for g in (names.FLOOR_GEOM, *names.WHEEL_GEOMS)]
    assert (model.geom_condim[touching] == 3).all()  # no rolling friction anywhere
    ideal = UnicyclePlant(walker_params(), physics_step())
    for plant in (mj, ideal):
        plant.set_brakes(BrakeCommand())  # released
        _push(plant, 5.0)
        _roll(plant, 2.0)
        plant.apply_handle_forces(HandleForces())
        _roll(plant, 0.1)  # contact forces settle (time constant 12.5 ms)
    start = [plant.truth() for plant in (mj, ideal)]
    for plant in (mj, ideal):
        _roll(plant, 1.0)
    rates = [
        math.log(a.v / b.v) / (b.t - a.t)
        for a, b in zip(start, (plant.truth() for plant in (mj, ideal)), strict=True)
    ]

    geometry = _walker_geometry(model)
    m_c = p.m + _caster_spin_mass(model)
    expected = (2 * p.b_w / p.r**2 + _caster_drag(model)) / m_c
    tau = 1.0 / expected
    creep = _creep_per_newton(model, _geom(model, names.REAR_WHEEL_GEOM_LEFT))
    tol = mj.physics_step / (2 * tau) + geometry["delta_rear"] / p.r + creep * p.b_w / p.r**2
    _band("coast-down rate, walker [1/s]", expected, rates[0], tol)
    assert abs(rates[0] / (2 * p.b_w / (p.m * p.r**2)) - 1.0) > tol  # casters' spin resolved
    assert rates[1] == pytest.approx(2 * p.b_w / (p.m * p.r**2), rel=1e-9)


# =========================================================== 2. terminal speed, full brake


def test_terminal_speed_of_a_wheel_against_the_full_damper() -> None:
    """A motor torque tau against hinge damping b_w and a damper at level 1 (kv = b_max):
    omega = tau / (b_w + b_max), and the carriage rolls at v = (r - delta/2) omega.

    At the terminal speed nothing accelerates, so the contact carries no tangential force and
    does not creep: both within SOLVER_RTOL plus the transient exp(-T / tau_2),
    tau_2 = inertia / (b_w + b_max). The contact point is midway in the penetration (lever
    r - delta / 2, the walker's rolling radius below).
    """
    w = WHEEL
    model = mujoco.MjModel.from_xml_string(WHEEL_ON_A_PLANE.format(**w))
    data = mujoco.MjData(model)
    h = model.opt.timestep
    mujoco.mj_step(model, data, nstep=round(1.0 / h))
    torque, seconds = 0.3, 4.0
    data.ctrl[model.actuator("brake").id] = 1.0
    data.ctrl[model.actuator("drive").id] = torque
    mujoco.mj_step(model, data, nstep=round(seconds / h))
    _no_warnings(data)
    inertia = (w["carriage"] + w["m_w"]) * w["r"] ** 2 + w["i_w"] + w["armature"]
    b = w["b_w"] + w["b_max"]
    rtol = SOLVER_RTOL + math.exp(-seconds * b / inertia)
    omega = float(data.qvel[2])
    _band("terminal wheel speed, wheel on a plane [rad/s]", torque / b, omega, rtol)
    lever = w["r"] - _penetrations(model, data)["tyre"] / 2
    _band("its rolling speed over (r - delta/2) [rad/s]", omega, float(data.qvel[0]) / lever, rtol)


def test_terminal_speed_of_the_walker_against_both_viscous_brakes() -> None:
    """Push F on each handle (tau^h = r F per wheel), both brakes at level 1:
    alpha' = r F / (b_w + b_max), v = r alpha'.

    Tolerances, derived: the floor pushes each wheel back with F on the lever r - delta/2, so
    alpha' = F (r - delta/2) / (b_w + b_max): from 0 to delta_rear / (2 r) below the closed form
    (the push unloads the rear wheels, so delta <= its home value); v = (r - delta/2) alpha' plus
    the creep c F of the rear contacts: within delta_rear / r + c F / v. Plus the transient
    exp(-T / tau_2), tau_2 = m_c r^2 / (2 (b_w + b_max)) = 0.25 s. Measured -0.050 % and -0.068 %.
    """
    plant = MujocoPlant()
    model, p = plant.model, walker_params()  # the MJCF as written, not the plant's report
    force, seconds = 5.0, 3.0
    plant.set_brakes(BrakeCommand(1.0, 1.0))
    _push(plant, force)
    _roll(plant, seconds)
    truth = plant.truth()

    geometry = _walker_geometry(model)
    assert isinstance(plant.brake, ViscousBrake)
    b = p.b_w + plant.brake.b_max  # level 1: b^b = b_max of the brake model
    spin, v_ideal = p.r * force / b, p.r * p.r * force / b
    transient = math.exp(-seconds * 2 * b / ((p.m + _caster_spin_mass(model)) * p.r**2))
    lever = geometry["delta_rear"] / (2 * p.r)
    creep = _creep_per_newton(model, _geom(model, names.REAR_WHEEL_GEOM_LEFT)) * force
    for side, measured in (("left", truth.wheel_speed_left), ("right", truth.wheel_speed_right)):
        low, high = spin * (1 - lever - transient), spin * (1 + SOLVER_RTOL)
        _check(f"terminal wheel speed, walker, {side} [rad/s]", spin, measured, low, high)
    _band("terminal speed, walker [m/s]", v_ideal, truth.v, 2 * lever + creep / v_ideal + transient)


# ========================================================== 3. yaw rate, one wheel braked


def test_yaw_rate_pivoting_on_the_wheel_held_by_the_friction_brake() -> None:
    """Left friction brake at capacity (0.5 N m; it holds 0.35 N m), right free, F = 3 N on each
    handle: the walker pivots about the left contact. The casters and the held wheel do no work,
    so power balance F d omega = b_w alpha_r'^2 with alpha_r' = omega d / r gives
    omega = F r^2 / (b_w d) (0.6 rad/s), the unicycle's prediction (simulated here too).

    Tolerance, derived (relative): rolling radius delta_rear / r
    (alpha_r' = omega d / (r - delta/2)); handle forces re-aimed every step (advance(1)), off
    by omega h in direction, whose lateral part does work on both handles' lateral speed
    |x_h| omega: 2 omega h |x_h| / d; losses over the input power F d omega: rear contact creep
    c (f_l^2 + f_r^2), f_l <= capacity / r, f_r = F, and the sideways slip of the rear contacts
    (omitted J'q'), at most d omega^2 / b, against the centripetal force m_body omega^2 rho_G
    (rho_G from the pivot to the CoM). Measured -0.16 %, bound 0.36 %. The held wheel creeps at
    most R_f C / b_f (its friction row: R_f = (1 - d) / d invweight, b_f = 2 / (d_max timeconst)
    of solreffriction/solimpfriction).
    """
    brake = FrictionBrake(torque_max=0.5)
    force, seconds = 3.0, 8.0
    mj = MujocoPlant(brake=brake)
    ideal = UnicyclePlant(walker_params(), physics_step(), brake=brake)
    for plant, steps in ((mj, 1), (ideal, TICK)):
        plant.set_brakes(BrakeCommand(1.0, 0.0))
        _push(plant, force)
        _roll(plant, seconds, steps)
    truth, predicted = mj.truth(), ideal.truth()

    model, p = mj.model, walker_params()  # the MJCF as written, not the plant's report
    expected = force * p.r**2 / (p.b_w * p.d)
    assert predicted.omega == pytest.approx(expected, rel=1e-5)  # the unicycle's steady pivot
    geometry = _walker_geometry(model)
    rear = _geom(model, names.REAR_WHEEL_GEOM_LEFT)
    power = force * p.d * expected
    creep = _creep_per_newton(model, rear) * ((brake.torque_max / p.r) ** 2 + force**2) / power
    rho_g = math.hypot(p.a, p.d / 2)
    side_slip = (p.m_body * expected**2 * rho_g) * (
        p.d * expected**2 / _reference_damping(model, rear)
    )
    direction = 2 * expected * mj.physics_step * abs(p.handle_x) / p.d
    tol = geometry["delta_rear"] / p.r + direction + creep + side_slip / power
    _band("yaw rate pivoting on the held wheel [rad/s]", predicted.omega, truth.omega, tol)

    creep_limit = _dof_friction_creep(model, names.REAR_WHEEL_JOINT_LEFT, brake.torque_max)
    assert abs(truth.wheel_speed_left) <= creep_limit
    assert truth.tau_b_left > -brake.torque_max  # held within its capacity


def test_yaw_rate_with_one_viscous_brake_at_level_one_needs_the_caster_forces() -> None:
    """Left viscous brake at level 1, F = 5 N on each handle: MuJoCo turns 2.5 % faster than the
    unicycle predicts (0.395 against 0.386 rad/s), outside any contact or integrator effect.

    Why: the casters. The ideal model lumps their masses into the chassis, but in MuJoCo each
    caster is a body on a free swivel that trails its contact, so its contact takes the lateral
    force that balances the swivel moments (the caster's mass behind the swivel axis under the
    centripetal acceleration, and the normal load on the swivel axis tilted by the chassis' roll
    and pitch on its soft contacts). Those forces point to the turn centre, 0.54 m ahead of the
    axle: +0.024 N m of yaw moment and -0.026 N along the heading here. Added to the ideal
    steady turn (``_steady_turn``) they account for the difference: the rest is -0.14 %.

    Tolerance on that rest, derived (relative): rolling radius delta_rear / r; the side-slip
    angle omega / b of the rear contacts (omitted J'q', checked below: the walker drifts out of
    the turn at v omega / b), which tilts every force of the turn balance by that angle; handle
    forces off by omega h in direction. Bound 0.44 %. The rest scales with 1 / b (-0.06 % with the
    floor's solref made 0.005 like the wheels'), so it is contact softness, not integration
    (it is the same at h = 0.5 ms).
    """
    force, seconds, levels = 5.0, 8.0, (1.0, 0.0)
    mj = MujocoPlant()
    ideal = UnicyclePlant(walker_params(), physics_step())
    for plant, steps in ((mj, 1), (ideal, TICK)):
        plant.set_brakes(BrakeCommand(*levels))
        _push(plant, force)
        _roll(plant, seconds, steps)
    truth, predicted = mj.truth(), ideal.truth()
    model, p = mj.model, walker_params()  # the MJCF as written, not the plant's report

    _, w_plain = _steady_turn(p, force, levels)
    assert predicted.omega == pytest.approx(w_plain, rel=1e-5)  # the unicycle is the closed form
    caster_force, caster_moment = _caster_wrench(mj)
    _, w_casters = _steady_turn(p, force, levels, caster_force, caster_moment)

    geometry = _walker_geometry(model)
    b = _reference_damping(model, _geom(model, names.REAR_WHEEL_GEOM_LEFT))
    tol = geometry["delta_rear"] / p.r + truth.omega / b + truth.omega * mj.physics_step
    _band("yaw rate, one viscous brake, unicycle + casters [rad/s]", w_casters, truth.omega, tol)
    off = truth.omega / predicted.omega - 1.0
    print(f"  the unicycle alone: {predicted.omega:.6g} rad/s ({off:+.3%})")
    assert abs(truth.omega / predicted.omega - 1.0) > tol  # the casters are what it misses
    assert caster_moment > 0.0 and caster_force < 0.0

    # The drift out of the turn: between the two rear hubs' v omega / b.
    hubs = sorted(abs(p.r * s) for s in (truth.wheel_speed_left, truth.wheel_speed_right))
    drift = truth.v * truth.omega / b
    _check(
        "drift out of the turn [m/s]",
        drift,
        -truth.lateral_slip,
        *(x * truth.omega / b for x in hubs),
    )


# ========================================================================== 4. tipping over


def test_caster_load_on_a_slope_and_the_tip_over_slope() -> None:
    """Held on an uphill slope beta (gravity tilted backwards, wheels locked), the casters carry
    N_c = m g (a cos beta - h sin beta) / L (moments about the rear contact line; the free casters
    take no tangential force): zero at beta_tip = atan(a / h), the support polygon's edge, which
    is ``tip_over_angle`` (the plant's tipped-over threshold).

    Tolerance on N_c, derived: the soft contacts pitch the chassis by at most theta_b
    (``_pitch_bound``), moving the CoM by h theta_b over the contacts: m g h theta_b / L = 0.05 N
    (measured <= 0.021 N). At beta_tip - 0.01 rad the walker stays on its casters; at
    beta_tip + 0.01 it falls back within 2 s (the margin is 12 theta_b).
    """
    model = load_model()
    p = walker_params_from(model)
    geometry = _walker_geometry(model)
    weight, a, h, span = p.m_body * GRAVITY, p.a, geometry["h"], geometry["L"]
    tol = weight * h * _pitch_bound(model, p, geometry) / span
    beta_tip = math.atan2(a, h)
    assert tip_over_angle(model) == pytest.approx(beta_tip, abs=_pitch_bound(model, p, geometry))

    def held_on(beta: float, seconds: float) -> tuple[mujoco.MjModel, mujoco.MjData, float]:
        m = load_model()
        data = home_data(m)
        m.opt.gravity[:] = (-GRAVITY * math.sin(beta), 0.0, -GRAVITY * math.cos(beta))
        _lock_rear_wheels(m, data)
        return m, data, _step_watching_tilt(m, data, seconds)

    for beta in (0.0, 0.2, 0.35):
        m, data, _ = held_on(beta, 1.0)
        expected = weight * (a * math.cos(beta) - h * math.sin(beta)) / span
        load = _caster_load(m, data)
        _check(
            f"caster load on a {beta} rad slope [N]", expected, load, expected - tol, expected + tol
        )
    m, data, worst = held_on(beta_tip - 0.01, 2.0)
    assert _caster_load(m, data) > 0.0 and worst < 0.01
    _, _, worst = held_on(beta_tip + 0.01, 2.0)
    assert worst > 1.0


def test_backward_pull_at_the_handles_that_tips_the_walker() -> None:
    """Wheels held, a horizontal pull F backwards at the handles (height H): the casters carry
    N_c = (m g a - F H) / L, zero at F_tip = m g a / H (16.2 N).

    Through the plant (its handle-force wrench about the CoM). Tolerance on N_c as for the slope,
    m g h theta_b / L; on F_tip (extrapolated from three pulls) that over H / L. The plant
    raises "tipped over" at 1.02 F_tip; at 0.98 F_tip the casters stay loaded.
    """
    model = load_model()
    p = walker_params_from(model)
    geometry = _walker_geometry(model)
    weight, span, height = p.m_body * GRAVITY, geometry["L"], geometry["H"]
    tol = weight * geometry["h"] * _pitch_bound(model, p, geometry) / span
    f_tip = weight * p.a / height

    plant = MujocoPlant()
    pulls, loads = (0.0, 8.0, 14.0), []
    for pull in pulls:
        plant.reset(Pose(0.0, 0.0, 0.0))
        plant.set_brakes(BrakeCommand(hold=True))
        _push(plant, -pull / 2)
        _roll(plant, 1.0)
        loads.append(_caster_load(plant.model, plant.data))
        expected = (weight * p.a - pull * height) / span
        _check(
            f"caster load under a {pull} N pull [N]",
            expected,
            loads[-1],
            expected - tol,
            expected + tol,
        )
    slope, intercept = np.polyfit(pulls, loads, 1)
    margin = tol * span / height
    _check(
        "pull that tips the walker [N]", f_tip, -intercept / slope, f_tip - margin, f_tip + margin
    )

    for factor, tips in ((1.02, True), (0.98, False)):
        plant.reset(Pose(0.0, 0.0, 0.0))
        plant.set_brakes(BrakeCommand(hold=True))
        _push(plant, -factor * f_tip / 2)
        if tips:
            with pytest.raises(PhysicsError, match="tipped over"):
                _roll(plant, 3.0)
        else:
            _roll(plant, 2.0)
            assert _caster_load(plant.model, plant.data) > 0.0


def test_pitched_back_on_a_flat_floor_the_walker_balances_over_its_axle() -> None:
    """Tilted back on a flat floor (casters lifted) the walker rocks on its round rear wheels,
    whose contacts stay under the hubs: it balances when the CoM is over the axle,
    phi_b = atan(a / (h - z_hub)) = 29.9 deg, not at the support-polygon angle
    ``tip_over_angle`` = atan(a / h) = 22.9 deg (that one holds on a slope, where the contact
    points stay put). Released at rest 0.02 rad inside phi_b it falls back onto its casters,
    0.02 rad beyond it falls over (the plant's tipped-over check fires from 22.9 deg on).
    """
    model = load_model()
    p = walker_params_from(model)
    geometry = _walker_geometry(model)
    phi_b = math.atan2(p.a, geometry["h"] - geometry["hub"])
    for offset, falls in ((-0.02, False), (0.02, True)):
        m = load_model()
        data = home_data(m)
        pitch = phi_b + offset  # nose up, about the rear axle (the chassis origin)
        data.qpos[3:7] = (math.cos(pitch / 2), 0.0, -math.sin(pitch / 2), 0.0)
        _lock_rear_wheels(m, data)
        worst = _step_watching_tilt(m, data, 1.5)
        if falls:
            assert worst > 1.0
        else:
            assert abs(_chassis_pitch(m, data)) < 0.01 and _caster_load(m, data) > 0.0


# =============================================================== 5. friction brake holding


def test_friction_brakes_hold_a_push_up_to_capacity_over_radius() -> None:
    """Both friction brakes at capacity C = 0.5 N m; the push on each handle ramps up at
    k = 0.2 N/s: the wheels start to turn at F* = C / r (5 N), the box constraint's torque then
    exactly C.

    Bounds, derived: the floor's force acts on the lever r - delta/2 <= r, so F* lies in
    [C / r, C / (r - delta/2)]; "turning" is a wheel speed above omega_th = 1e-3 rad/s, 25 times
    the held wheel's creep R_f C / b_f, reached sqrt(k omega_th r m_c) later in force (after
    breakaway m_c r omega' = 2 k t, the damping adds b_w omega_th / r), plus two ticks of ramp
    (the force is a staircase, and the speed is sampled once a tick).
    Measured +0.32 %, bound +0.36 %.
    """
    capacity, rate, tick, threshold = 0.5, 0.2, 0.01, 1e-3
    plant = MujocoPlant(brake=FrictionBrake(torque_max=capacity))
    model, p = plant.model, walker_params()  # the MJCF as written, not the plant's report
    plant.set_brakes(BrakeCommand(hold=True))
    force = 0.0
    while True:
        _push(plant, force)
        plant.advance(TICK)
        truth = plant.truth()
        if max(abs(truth.wheel_speed_left), abs(truth.wheel_speed_right)) > threshold:
            break
        force += rate * tick
        assert force < 2 * capacity / p.r, "never started to roll"
    assert truth.tau_b_left == pytest.approx(-capacity, abs=1e-9)

    geometry = _walker_geometry(model)
    m_c = p.m + _caster_spin_mass(model)
    lag = math.sqrt(rate * threshold * p.r * m_c) + p.b_w * threshold / p.r + 2 * rate * tick
    lever = p.r - geometry["delta_rear"] / 2
    closed = capacity / p.r
    _check(
        "push held per handle [N]",
        closed,
        force,
        closed * (1 - SOLVER_RTOL),
        capacity / lever + lag,
    )

    assert threshold > 20 * _dof_friction_creep(model, names.REAR_WHEEL_JOINT_LEFT, capacity)


# ============================================================ 6. the slope the brakes hold


def test_box_slides_at_the_friction_angle() -> None:
    """A box on a plane whose gravity tilts at k = 2e-3 rad/s starts to slide at atan(mu): the
    elliptic cone with impratio 10 keeps the Coulomb limit mu (MuJoCo regularises the cone, not
    the coefficient). Bound: sliding is a speed above v_th = 1e-3 m/s, reached
    sqrt(2 v_th k / g) later in slope (v = g k t^2 / 2 after onset), plus three updates of the
    ramp (gravity is a staircase of 5-step holds, the speed is sampled once an update, and the
    slope counter runs one update ahead)."""
    rate, threshold, steps = 2e-3, 1e-3, 5
    for mu in (0.05, 0.3):
        model = mujoco.MjModel.from_xml_string(BOX_ON_A_SLOPE.format(mu=mu))
        data = mujoco.MjData(model)
        mujoco.mj_step(model, data, nstep=250)
        alpha = 0.0
        while data.qvel[0] <= threshold:
            model.opt.gravity[:] = (GRAVITY * math.sin(alpha), 0.0, -GRAVITY * math.cos(alpha))
            mujoco.mj_step(model, data, nstep=steps)
            alpha += rate * steps * model.opt.timestep
            assert alpha < 2 * math.atan(mu), "never slid"
        _no_warnings(data)
        lag = math.sqrt(2 * threshold * rate / GRAVITY) + 3 * rate * steps * model.opt.timestep
        _check(
            f"slope where a box slides, mu {mu} [rad]",
            math.atan(mu),
            alpha,
            math.atan(mu),
            math.atan(mu) + lag,
        )


@pytest.mark.parametrize("mu", [1.0, 0.05])
def test_slope_on_which_the_braked_walker_starts_to_roll_or_slide(mu: float) -> None:
    """Both friction brakes at capacity C = 0.5 N m, facing downhill, the slope ramping up: the
    walker rolls (brakes slip, wheels turn) at sin(alpha) = 2 C / (m g r), or slides (wheels
    still) once m g sin(alpha) exceeds mu N_r, N_r = m g (cos(alpha) (L - a) - sin(alpha) h) / L
    the rear load (the casters roll freely): tan(alpha) = mu (L - a) / (L + mu h), whichever is
    lower. mu = 1: rolls at 0.1107 rad (traction would hold to 0.40); mu = 0.05: slides at
    0.0342 rad.

    Bounds, derived: rolling, the lever r - delta/2 moves the onset up by at most
    tan(alpha) delta / (2 r); sliding, the pitch bound moves N_r by m g h theta_b / L. The
    detection (wheel speed above 1e-3 rad/s, or walker speed above 1e-3 m/s with the wheels
    still) comes sqrt(2 v_th k m_c / (m g)) later in slope at ramp rate k (v = g k t^2 / 2
    after onset; rolling, the wheels' damping 2 b_w omega_th / r adds to the force), plus three
    ramp updates (as for the box). The ramp is fast (0.02 rad/s) to
    80 % of the lower prediction, then k = 1e-3 rad/s (sliding 2e-4 rad/s).
    """
    capacity, steps = 0.5, 5
    model = load_model(walker=WalkerSpec(floor_friction=mu))
    p = walker_params_from(model)
    geometry = _walker_geometry(model)
    weight, a, h, span = p.m_body * GRAVITY, p.a, geometry["h"], geometry["L"]
    rolls_at = math.asin(2 * capacity / (weight * p.r))
    slides_at = math.atan(mu * (span - a) / (span + mu * h))
    rolls = rolls_at < slides_at
    expected = min(rolls_at, slides_at)

    data = home_data(model)
    dofs = [
        model.jnt_dofadr[model.joint(j).id]
        for j in (names.REAR_WHEEL_JOINT_LEFT, names.REAR_WHEEL_JOINT_RIGHT)
    ]
    model.dof_frictionloss[dofs] = capacity
    rate = 1e-3 if rolls else 2e-4
    spin_th, speed_th = 1e-3, 1e-3
    alpha, moved = 0.0, None
    while moved is None:
        model.opt.gravity[:] = (GRAVITY * math.sin(alpha), 0.0, -GRAVITY * math.cos(alpha))
        mujoco.mj_step(model, data, nstep=steps)
        alpha += (0.02 if alpha < 0.8 * expected else rate) * steps * model.opt.timestep
        spin = max(abs(float(data.qvel[dof])) for dof in dofs)
        if spin > spin_th:
            moved = "rolled"
        elif float(data.joint(names.ROOT_JOINT).qvel[0]) > speed_th:
            moved = "slid"
        assert alpha < 2 * expected, "never moved"
    _no_warnings(data)

    update = 3 * rate * steps * model.opt.timestep
    m_c = p.m + _caster_spin_mass(model)
    if rolls:
        assert moved == "rolled"
        lag = math.sqrt(2 * spin_th * p.r * rate * m_c / (p.m_body * GRAVITY)) + update
        lag += 2 * p.b_w * spin_th / (p.r * weight)  # the wheels' damping at the threshold
        lever = math.tan(rolls_at) * geometry["delta_rear"] / (2 * p.r)
        high = rolls_at + lever + lag
        _check(
            f"slope where the walker rolls, mu {mu} [rad]",
            rolls_at,
            alpha,
            rolls_at * (1 - SOLVER_RTOL),
            high,
        )
    else:
        assert moved == "slid"
        lag = math.sqrt(2 * speed_th * rate / GRAVITY) + update
        rear_load = weight * (math.cos(slides_at) * (span - a) - h * math.sin(slides_at)) / span
        shift = slides_at * weight * h * _pitch_bound(model, p, geometry) / span / rear_load
        low, high = slides_at - shift, slides_at + shift + lag
        _check(f"slope where the walker slides, mu {mu} [rad]", slides_at, alpha, low, high)
