"""Every MJCF name the code touches, the model loader, and parameters read from the compiled model.

The MJCF (``models/friwalk.xml``) is the single source of physical truth: r, d, b_w, b_max, the
masses and inertias are read here from the compiled ``mujoco.MjModel`` and never typed twice.
Conventions (docs/method.md, section 1): the walker's reference point is the rear-axle mid-point (site
``axle_mid`` at the chassis body origin), body frame x forward, y left, z up.
"""

from __future__ import annotations

import functools
import math
import warnings
from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np

from friwalk_mj.controllers.validation import InvalidParameter
from friwalk_mj.controllers.walker import WalkerParams
from friwalk_mj.models import SCENE_XML
from friwalk_mj.walker_spec import WalkerSpec

# Bodies.
CHASSIS_BODY = "chassis"
REAR_WHEEL_BODY_LEFT = "rear_wheel_left"
REAR_WHEEL_BODY_RIGHT = "rear_wheel_right"
CASTER_FORK_BODY_LEFT = "caster_fork_left"
CASTER_FORK_BODY_RIGHT = "caster_fork_right"
CASTER_WHEEL_BODY_LEFT = "caster_wheel_left"
CASTER_WHEEL_BODY_RIGHT = "caster_wheel_right"

# Joints.
ROOT_JOINT = "root"
REAR_WHEEL_JOINT_LEFT = "rear_wheel_left_joint"
REAR_WHEEL_JOINT_RIGHT = "rear_wheel_right_joint"
CASTER_SWIVEL_JOINT_LEFT = "caster_swivel_left_joint"
CASTER_SWIVEL_JOINT_RIGHT = "caster_swivel_right_joint"
CASTER_WHEEL_JOINT_LEFT = "caster_wheel_left_joint"
CASTER_WHEEL_JOINT_RIGHT = "caster_wheel_right_joint"

# Geoms.
FLOOR_GEOM = "floor"
REAR_WHEEL_GEOM_LEFT = "rear_wheel_left"
REAR_WHEEL_GEOM_RIGHT = "rear_wheel_right"
CASTER_WHEEL_GEOM_LEFT = "caster_wheel_left"
CASTER_WHEEL_GEOM_RIGHT = "caster_wheel_right"

# Actuators: viscous brakes, torque -kv * ctrl * wheel speed, ctrl = b^b / b_max in [0, 1].
BRAKE_ACTUATOR_LEFT = "brake_left"
BRAKE_ACTUATOR_RIGHT = "brake_right"

# Equality constraints: holding brakes (joint locks), inactive unless engaged at run time.
HOLD_EQUALITY_LEFT = "hold_left"
HOLD_EQUALITY_RIGHT = "hold_right"

# Sites.
AXLE_MID_SITE = "axle_mid"
HANDLE_SITE_LEFT = "handle_left"
HANDLE_SITE_RIGHT = "handle_right"
IMU_SITE = "imu"

# Sensors.
ENCODER_SENSOR_LEFT = "encoder_left"
ENCODER_SENSOR_RIGHT = "encoder_right"
WHEEL_SPEED_SENSOR_LEFT = "wheel_speed_left"
WHEEL_SPEED_SENSOR_RIGHT = "wheel_speed_right"
ACCELEROMETER_SENSOR = "imu_accel"
GYRO_SENSOR = "imu_gyro"

# Added by load_model with a WalkerSpec (the plant's instruments, not in the plain MJCF): a
# touch sensor per rear wheel, the floor's normal force on it (the truth's rear_load_*).
REAR_LOAD_SITE_LEFT = "rear_load_left"
REAR_LOAD_SITE_RIGHT = "rear_load_right"
REAR_LOAD_SENSOR_LEFT = "rear_load_left"
REAR_LOAD_SENSOR_RIGHT = "rear_load_right"

# Keyframes.
HOME_KEYFRAME = "home"

# Added by a WalkerSpec with payload_mass > 0 only (not in the plain MJCF).
PAYLOAD_BODY = "payload"

# The walker's wheels: every geom that touches the floor (WalkerSpec.floor_friction).
WHEEL_GEOMS = (
    REAR_WHEEL_GEOM_LEFT,
    REAR_WHEEL_GEOM_RIGHT,
    CASTER_WHEEL_GEOM_LEFT,
    CASTER_WHEEL_GEOM_RIGHT,
)

# Relative tolerance for "left equals right" checks on the compiled model.
_SYMMETRY_RTOL = 1e-9


class ModelError(InvalidParameter):
    """The MJCF does not compile cleanly or does not have the walker's expected structure."""


def _apply_walker(spec: mujoco.MjSpec, walker: WalkerSpec) -> None:
    """Edit the spec: payload body (point mass on the chassis), wheel/floor friction, gravity."""
    if walker.payload_mass > 0.0:
        chassis = spec.body(CHASSIS_BODY)
        if chassis is None:
            raise ModelError(f"model has no body named {CHASSIS_BODY!r}")
        payload = chassis.add_body(name=PAYLOAD_BODY, pos=[walker.payload_x, 0.0, walker.payload_z])
        # A point mass: no joint, so zero rotational inertia is allowed; its inertia about the
        # axle is m (x^2) exactly as with_payload() adds it.
        payload.explicitinertial = True
        payload.mass = walker.payload_mass
        payload.ipos = [0.0, 0.0, 0.0]
        payload.inertia = [0.0, 0.0, 0.0]
    for name in (FLOOR_GEOM, *WHEEL_GEOMS):
        geom = spec.geom(name)
        if geom is None:
            raise ModelError(f"model has no geom named {name!r}")
        # Contact friction is the max over the two geoms: set both sides.
        geom.friction = [walker.floor_friction, geom.friction[1], geom.friction[2]]
    spec.option.gravity = list(walker.gravity)
    if walker.caster_trail is not None:
        _set_caster_trail(spec, walker.caster_trail)
    _add_rear_load_sensors(spec)


def _add_rear_load_sensors(spec: mujoco.MjSpec) -> None:
    """A touch sensor on each rear wheel body: the sum of the normal forces (the first row of
    ``mj_contactForce``) of the contacts of that body whose point lies in the sensor's site
    volume, contacts without constraint rows or with no positive normal force adding nothing.
    The site is a sphere about the hub of ten wheel radii: every contact point of the wheel
    (within a radius of the hub, plus the penetration) lies inside it, so the sensor reads the
    wheel's whole normal load. Sites and sensors leave the dynamics unchanged; the value is in
    ``sensordata``, which a batched engine can read without the contact arrays."""
    sides = (
        (REAR_WHEEL_BODY_LEFT, REAR_WHEEL_GEOM_LEFT, REAR_LOAD_SITE_LEFT, REAR_LOAD_SENSOR_LEFT),
        (
            REAR_WHEEL_BODY_RIGHT,
            REAR_WHEEL_GEOM_RIGHT,
            REAR_LOAD_SITE_RIGHT,
            REAR_LOAD_SENSOR_RIGHT,
        ),
    )
    for body_name, geom_name, site_name, sensor_name in sides:
        body, geom = spec.body(body_name), spec.geom(geom_name)
        if body is None or geom is None:
            raise ModelError(f"model has no rear wheel body and geom named {body_name!r}")
        body.add_site(
            name=site_name,
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[10.0 * float(geom.size[0]), 0.0, 0.0],
            group=5,
            rgba=[0.0, 0.0, 0.0, 0.0],
        )
        spec.add_sensor(
            name=sensor_name,
            type=mujoco.mjtSensor.mjSENS_TOUCH,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=site_name,
        )


def _set_caster_trail(spec: mujoco.MjSpec, trail: float) -> None:
    """Move each caster wheel's hub ``trail`` behind its swivel axis (body x of the fork), and
    stretch the fork's visual box from the axis to the hub (1 cm beyond either end, as in the
    packaged MJCF)."""
    for fork_name, wheel_name in (
        (CASTER_FORK_BODY_LEFT, CASTER_WHEEL_BODY_LEFT),
        (CASTER_FORK_BODY_RIGHT, CASTER_WHEEL_BODY_RIGHT),
    ):
        wheel = spec.body(wheel_name)
        if wheel is None:
            raise ModelError(f"model has no body named {wheel_name!r} (walker.caster_trail)")
        wheel.pos = [-trail, wheel.pos[1], wheel.pos[2]]
        fork = spec.geom(fork_name)
        if fork is not None:
            fork.pos = [-trail / 2.0, fork.pos[1], fork.pos[2]]
            fork.size = [trail / 2.0 + 0.01, fork.size[1], fork.size[2]]


@functools.lru_cache(maxsize=8)
def reference_model(path: Path | str = SCENE_XML) -> mujoco.MjModel:
    """A compiled model shared for reading only (geometry for recordings); never step or edit it."""
    return load_model(path)


def load_model(path: Path | str = SCENE_XML, walker: WalkerSpec | None = None) -> mujoco.MjModel:
    """Compile an MJCF file, optionally with a :class:`~friwalk_mj.walker_spec.WalkerSpec`'s
    payload, floor and slope applied (via MjSpec).

    ``walker=None`` compiles the file as written. With a spec the payload (if any) is a
    joint-less body ``payload`` on the chassis with a point mass, the floor and all four wheel
    geoms get friction ``floor_friction`` (MuJoCo takes the larger of the two geoms' values),
    and ``option.gravity`` is tilted by ``slope``; each rear wheel gets a touch sensor of its
    normal load (``REAR_LOAD_SENSOR_*``). The keyframe ``home`` is kept (at a slope or
    with a payload the walker settles by a fraction of a millimetre).

    Raises:
        ModelError: on a parse or compile error, and on any compiler warning (a model that
            compiles with warnings is treated as broken).
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            spec = mujoco.MjSpec.from_file(str(path))
            if walker is not None:
                _apply_walker(spec, walker)
            model = spec.compile()
        except ValueError as error:
            raise ModelError(f"{path}: {error}") from error
    messages = [str(w.message) for w in caught]
    if messages:
        raise ModelError(f"{path}: compiler warnings: {'; '.join(messages)}")
    return model


def _id(model: mujoco.MjModel, obj: mujoco.mjtObj, name: str) -> int:
    index = mujoco.mj_name2id(model, obj, name)
    if index < 0:
        raise ModelError(f"model has no {obj.name.removeprefix('mjOBJ_').lower()} named {name!r}")
    return index


def _same(pair: Sequence[float], what: str) -> float:
    left, right = pair
    if not math.isclose(left, right, rel_tol=_SYMMETRY_RTOL, abs_tol=1e-12):
        raise ModelError(f"{what} differs between left ({left!r}) and right ({right!r})")
    return left


def home_data(model: mujoco.MjModel) -> mujoco.MjData:
    """A fresh ``MjData`` at the ``home`` keyframe with ``mj_forward`` done."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, _id(model, mujoco.mjtObj.mjOBJ_KEY, HOME_KEYFRAME))
    mujoco.mj_forward(model, data)
    return data


def tip_over_angle(model: mujoco.MjModel) -> float:
    """Smallest static tip-over angle of the walker at home [rad].

    The support polygon is spanned by the lowest points of the four wheel geoms (centre minus
    radius along world z). Tilting about an edge e moves the centre of mass over that edge at
    phi_e = atan(s_e / h), s_e the horizontal distance of the centre of mass from the edge and h
    its height above the contact plane; beyond the smallest phi_e gravity tips the walker over.

    Raises:
        ModelError: when the centre of mass is not inside the support polygon.
    """
    data = home_data(model)
    chassis = _id(model, mujoco.mjtObj.mjOBJ_BODY, CHASSIS_BODY)
    # Around the polygon: rear left, front left, front right, rear right.
    contacts = []
    for name in (
        REAR_WHEEL_GEOM_LEFT,
        CASTER_WHEEL_GEOM_LEFT,
        CASTER_WHEEL_GEOM_RIGHT,
        REAR_WHEEL_GEOM_RIGHT,
    ):
        geom = _id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
        contacts.append(data.geom_xpos[geom] - np.array([0.0, 0.0, model.geom_size[geom, 0]]))
    com = data.subtree_com[chassis]
    height = float(com[2] - np.mean([c[2] for c in contacts]))
    signed = []
    for start, end in zip(contacts, contacts[1:] + contacts[:1], strict=True):
        edge = end[:2] - start[:2]
        offset = com[:2] - start[:2]
        signed.append(float(edge[0] * offset[1] - edge[1] * offset[0]) / float(np.hypot(*edge)))
    if not (all(x > 0.0 for x in signed) or all(x < 0.0 for x in signed)):
        raise ModelError("the centre of mass is outside the wheels' support polygon")
    return math.atan2(min(abs(x) for x in signed), height)


def walker_params_from_model(model: mujoco.MjModel) -> WalkerParams:
    """Read the walker's :class:`WalkerParams` from the compiled model at the home keyframe.

    With R the chassis orientation and p the ``axle_mid`` site (world), positions and inertias
    are taken in the chassis frame relative to p:

    - r: rear wheel radius (sphere or cylinder geom size[0]) [m]; d: distance of the two rear wheel
      centres along body y [m] (``axle_mid`` must be their mid-point);
    - b_w: rear hinge joint damping; b_max: damper kv = -gainprm[2] [N m s/rad];
    - m_body = sum of all walker body masses (wheels, forks, casters included) [kg];
    - a = body-x of the walker's centre of mass [m];
    - J_body = sum_i (R^T R_i I_i R_i^T R)_zz + m_i (x_i^2 + y_i^2) over walker bodies, with
      (x_i, y_i) their centres of mass in the chassis frame (parallel axis) [kg m^2]. Wheel spin is
      about body y and does not enter; caster swivel and caster wheel angles are those of home;
    - J_w = e^T I_wheel e + m_wheel rho^2 + armature, e the hinge axis, rho the distance of the
      wheel's centre of mass from it (zero by construction) [kg m^2];
    - handle_x, handle_y: the ``handle_left`` site in the chassis frame (``handle_right`` must
      mirror it) [m].

    Raises:
        ModelError: when a name is missing or the walker is not left-right symmetric.
    """
    obj = mujoco.mjtObj
    data = home_data(model)
    chassis = _id(model, obj.mjOBJ_BODY, CHASSIS_BODY)
    axle_site = _id(model, obj.mjOBJ_SITE, AXLE_MID_SITE)
    rot = data.xmat[chassis].reshape(3, 3)
    origin = data.site_xpos[axle_site]

    def local(point: np.ndarray) -> np.ndarray:
        return rot.T @ (point - origin)

    joints = [
        _id(model, obj.mjOBJ_JOINT, n) for n in (REAR_WHEEL_JOINT_LEFT, REAR_WHEEL_JOINT_RIGHT)
    ]
    geoms = [_id(model, obj.mjOBJ_GEOM, n) for n in (REAR_WHEEL_GEOM_LEFT, REAR_WHEEL_GEOM_RIGHT)]
    brakes = [
        _id(model, obj.mjOBJ_ACTUATOR, n) for n in (BRAKE_ACTUATOR_LEFT, BRAKE_ACTUATOR_RIGHT)
    ]
    handles = [_id(model, obj.mjOBJ_SITE, n) for n in (HANDLE_SITE_LEFT, HANDLE_SITE_RIGHT)]

    round_types = (int(mujoco.mjtGeom.mjGEOM_SPHERE), int(mujoco.mjtGeom.mjGEOM_CYLINDER))
    for geom in geoms:
        if int(model.geom_type[geom]) not in round_types:
            raise ModelError(f"geom {model.geom(geom).name!r} must be a sphere or a cylinder")
    r = _same([float(model.geom_size[g, 0]) for g in geoms], "rear wheel radius")

    centre_left, centre_right = (local(data.xpos[model.jnt_bodyid[j]]) for j in joints)
    d = float(centre_left[1] - centre_right[1])
    if not np.allclose((centre_left + centre_right) / 2.0, 0.0, atol=1e-9):
        raise ModelError(f"site {AXLE_MID_SITE!r} is not the mid-point of the rear wheel centres")

    b_w = _same([float(model.dof_damping[model.jnt_dofadr[j]]) for j in joints], "wheel damping")
    for act, joint in zip(brakes, joints, strict=True):
        if (
            int(model.actuator_trntype[act]) != int(mujoco.mjtTrn.mjTRN_JOINT)
            or int(model.actuator_trnid[act, 0]) != joint
            or int(model.actuator_gaintype[act]) != int(mujoco.mjtGain.mjGAIN_AFFINE)
            or not np.allclose(model.actuator_ctrlrange[act], (0.0, 1.0))
        ):
            raise ModelError(
                f"actuator {model.actuator(act).name!r} must be a <damper> on its "
                "rear wheel with ctrlrange 0 1"
            )
    b_max = _same([-float(model.actuator_gainprm[a, 2]) for a in brakes], "brake kv")

    walker_bodies = [b for b in range(model.nbody) if model.body_rootid[b] == chassis]
    m_body = float(model.body_subtreemass[chassis])
    com = local(data.subtree_com[chassis])
    a = float(com[0])
    if abs(com[1]) > 1e-9:
        raise ModelError(f"the walker's centre of mass is off the centre line by {com[1]!r} m")

    j_body = 0.0
    for body in walker_bodies:
        rot_i = rot.T @ data.ximat[body].reshape(3, 3)
        inertia = rot_i @ np.diag(model.body_inertia[body]) @ rot_i.T
        x, y, _ = local(data.xipos[body])
        j_body += float(inertia[2, 2] + model.body_mass[body] * (x * x + y * y))

    spin = []
    for joint in joints:
        body = model.jnt_bodyid[joint]
        axis = data.xaxis[joint]
        rot_w = data.ximat[body].reshape(3, 3)
        inertia = rot_w @ np.diag(model.body_inertia[body]) @ rot_w.T
        offset = data.xipos[body] - data.xanchor[joint]
        rho2 = float(offset @ offset - (offset @ axis) ** 2)
        spin.append(
            float(axis @ inertia @ axis)
            + float(model.body_mass[body]) * rho2
            + float(model.dof_armature[model.jnt_dofadr[joint]])
        )
    j_w = _same(spin, "wheel spin inertia")

    handle_left, handle_right = (local(data.site_xpos[s]) for s in handles)
    handle_x = _same([float(handle_left[0]), float(handle_right[0])], "handle x")
    handle_y = _same([float(handle_left[1]), -float(handle_right[1])], "handle |y|")

    return WalkerParams(
        r=r,
        d=d,
        b_w=b_w,
        b_max=b_max,
        m_body=m_body,
        J_body=j_body,
        J_w=j_w,
        a=a,
        handle_x=handle_x,
        handle_y=handle_y,
    )


@functools.lru_cache(maxsize=32)
def walker_params(walker: WalkerSpec = WalkerSpec()) -> WalkerParams:  # noqa: B008 - frozen
    """:func:`walker_params_from_model` of ``walker``'s MJCF compiled with its payload, floor and
    slope (payload included).

    This is what ``MujocoPlant(walker=...)`` reports as ``params``; ``walker.nominal`` gives the
    walker as its on-board computer knows it. Cached (the result is frozen): a sweep of
    thousands of runs compiles each walker once.
    """
    return walker_params_from_model(load_model(walker.scene, walker))


@functools.lru_cache(maxsize=32)
def standing_tip_angle(walker: WalkerSpec = WalkerSpec()) -> float:  # noqa: B008 - frozen
    """:func:`tip_over_angle` of ``walker``'s MJCF compiled with its payload, floor and slope,
    as ``MujocoPlant`` stands it [rad]; ModelError when its centre of mass is outside its
    wheels. The ideal plant, which cannot tip, is refused such a walker by it too."""
    return tip_over_angle(load_model(walker.scene, walker))


@functools.lru_cache(maxsize=8)
def physics_step(scene: Path | str = SCENE_XML) -> float:
    """The MJCF's integration step ``option.timestep`` [s], the one both plants integrate with."""
    return float(load_model(scene).opt.timestep)
