"""The MuJoCo walker as a :class:`~friwalk_mj.plant.Plant`.

Inputs are held over a control period and the physics is stepped in MuJoCo's C loop
(``mj_step(model, data, nstep=n)``); Python work is done once per ``advance`` call, not per step
(with an actuator lag, once per physics step: the applied level changes every step).

Frames: the reference point is the rear-axle mid-point, which is the chassis body origin (site
``axle_mid``); body frame x forward, y left. Handle forces are given in the body frame and are
turned into world forces once per ``advance`` call with the chassis orientation at its start
(at omega = 1 rad/s and 10 ms periods the force direction lags by at most 0.01 rad).

Brakes: each brake model kind has its actuation here (:data:`ACTUATIONS`, keyed by the model's
type):

- viscous (:class:`ViscousActuation`): the ``<damper>`` actuators, ctrl = level = b^b / b_max,
  torque -kv ctrl alpha' exactly (kv = b_max; a ``ViscousBrake.b_max`` other than the MJCF's is
  written into the actuators' gain, and ``params.b_max`` follows). Holding brake: a joint
  equality lock per rear wheel (``hold_left``/``hold_right``), engaged by ``BrakeCommand.hold``
  at the wheel's current angle and released when ``hold`` is false. It holds at any torque (a
  parking brake): engaging it on a rolling wheel stops the wheel within a few milliseconds
  (constraint time constant 5 ms).
- friction (:class:`FrictionActuation`): a Coulomb brake, ``dof_frictionloss`` of each rear wheel
  dof = level * torque_max; the dampers' ctrl is 0. MuJoCo's dof friction is a box constraint:
  while the wheel slips its torque is exactly the capacity (solver tolerance), at rest it is
  whatever holds the wheel, up to the capacity. Its softness is the wheel joints'
  ``solreffriction="0.004 1"`` (time constant 2 h, the smallest MuJoCo accepts) and
  ``solimpfriction`` d = 0.9999; the creep of a held wheel is then (1 - d)/d times its
  unconstrained acceleration over the reference damping, measured 3.2e-5 rad/s (3 um/s at the rim)
  under a push of 80 % of the capacity (0.4 N m of 0.5 N m); the walker itself creeps 0.07 mm/s
  there, all of it the soft floor contacts (as with the lock). ``hold`` = level 1 on both wheels
  (the friction brake holds by itself; no lock). No ``noslip_iterations`` anywhere: with
  frictionloss and damping on one hinge it decelerates unphysically (models/README.md).

The walker (``walker: WalkerSpec``): its MJCF with payload body, floor friction and tilted
gravity, compiled by :func:`~friwalk_mj.model.load_model`; ``params`` include the payload.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import ClassVar, TypeVar

import mujoco
import numpy as np

from friwalk_mj import model as names
from friwalk_mj.controllers import exact
from friwalk_mj.controllers.brakes import BrakeModel, FrictionBrake, ViscousBrake
from friwalk_mj.controllers.validation import InvalidParameter
from friwalk_mj.controllers.walker import WalkerParams, handle_forces_to_wheel_torques
from friwalk_mj.model import load_model, tip_over_angle, walker_params_from_model
from friwalk_mj.plant import (
    BrakeCommand,
    BrakeDriver,
    GroundTruth,
    HandleForces,
    PhysicsError,
    Pose,
)
from friwalk_mj.walker_spec import WalkerSpec

_F = TypeVar("_F", float, np.ndarray)


def _rotation(qw: _F, qx: _F, qy: _F, qz: _F) -> tuple[_F, _F, _F, _F, _F, _F, _F, _F, _F]:
    """The rotation matrix of a unit quaternion, row by row (r00, r01, ..., r22); of floats,
    or element by element of arrays (:meth:`MujocoPlant.truth_batch`)."""
    return (
        1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy),
        2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx),
        2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy),
    )  # fmt: skip


def _motion(
    quat: tuple[_F, _F, _F, _F],
    velocity: Sequence[_F],
    spins: tuple[_F, _F],
    centres: Sequence[Sequence[float]],
    radius: float,
    trig: tuple[Callable[[_F, _F], _F], Callable[[_F], _F], Callable[[_F], _F], Callable[[_F], _F]],
) -> tuple[_F, _F, _F, _F, _F, _F]:
    """(theta, v, omega, lateral_slip, slip_left, slip_right) of the chassis from its free
    joint's quaternion and velocity (v_x, v_y, v_z, w_x, w_y, w_z) and the rear wheels' spins
    (:meth:`MujocoPlant.truth` says what each is); of floats, or element by element of arrays,
    with ``trig`` = (atan2, cos, sin, sqrt) to match (``math``'s, or ``controllers.exact``'s
    and ``np.sqrt``)."""
    atan2, cos, sin, sqrt = trig
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = _rotation(*quat)
    theta = atan2(r10, r00)
    c, s = cos(theta), sin(theta)
    v_x, v_y, v_z, w_x, w_y, w_z = velocity
    omega = r20 * w_x + r21 * w_y + r22 * w_z
    # Contact slip of each rear wheel, in the chassis frame: the hub's velocity
    # v_b + w_b x p plus the wheel's (w_b + alpha' e_y) x (-r n), n = world z in the chassis
    # frame (the floor's normal), minus its normal part.
    n_x, n_y, n_z = r20, r21, r22
    b_x = r00 * v_x + r10 * v_y + r20 * v_z
    b_y = r01 * v_x + r11 * v_y + r21 * v_z
    b_z = r02 * v_x + r12 * v_y + r22 * v_z
    slips = []
    for (p_x, p_y, p_z), spin in zip(centres, spins, strict=True):
        h_x = b_x + w_y * p_z - w_z * p_y
        h_y = b_y + w_z * p_x - w_x * p_z
        h_z = b_z + w_x * p_y - w_y * p_x
        o_x, o_y, o_z = w_x, w_y + spin, w_z
        c_x = h_x - radius * (o_y * n_z - o_z * n_y)
        c_y = h_y - radius * (o_z * n_x - o_x * n_z)
        c_z = h_z - radius * (o_x * n_y - o_y * n_x)
        normal = c_x * n_x + c_y * n_y + c_z * n_z
        t_x, t_y, t_z = c_x - normal * n_x, c_y - normal * n_y, c_z - normal * n_z
        slips.append(sqrt(t_x * t_x + t_y * t_y + t_z * t_z))
    return theta, c * v_x + s * v_y, omega, -s * v_x + c * v_y, slips[0], slips[1]


def _damper(level: _F, b_max: _F | float, speed: _F) -> _F:
    """The damper brake's torque -lambda b_max alpha' [N m] at level lambda and wheel speed
    alpha' [rad/s]; of floats, or element by element of arrays."""
    return -level * b_max * speed


_MATH = (math.atan2, math.cos, math.sin, math.sqrt)
_EXACT = (exact.atan2, exact.cos, exact.sin, np.sqrt)


class _Wheels:
    """The rear wheels' ids in one compiled model: brake actuators, holding locks, dofs."""

    def __init__(self, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        obj = mujoco.mjtObj

        def ident(kind: mujoco.mjtObj, name: str) -> int:
            index = mujoco.mj_name2id(m, kind, name)
            if index < 0:
                raise InvalidParameter(f"model has no {kind.name} named {name!r}")
            return index

        self.model, self.data = m, d
        self.actuators = (
            ident(obj.mjOBJ_ACTUATOR, names.BRAKE_ACTUATOR_LEFT),
            ident(obj.mjOBJ_ACTUATOR, names.BRAKE_ACTUATOR_RIGHT),
        )
        self.holds = (
            ident(obj.mjOBJ_EQUALITY, names.HOLD_EQUALITY_LEFT),
            ident(obj.mjOBJ_EQUALITY, names.HOLD_EQUALITY_RIGHT),
        )
        joints = (
            ident(obj.mjOBJ_JOINT, names.REAR_WHEEL_JOINT_LEFT),
            ident(obj.mjOBJ_JOINT, names.REAR_WHEEL_JOINT_RIGHT),
        )
        for hold, joint in zip(self.holds, joints, strict=True):
            if (
                int(m.eq_type[hold]) != int(mujoco.mjtEq.mjEQ_JOINT)
                or int(m.eq_obj1id[hold]) != joint
            ):
                raise InvalidParameter(
                    f"equality {m.equality(hold).name!r} must lock its rear wheel"
                )
        self.qpos0 = tuple(float(m.qpos0[m.jnt_qposadr[j]]) for j in joints)
        self.dofs = tuple(int(m.jnt_dofadr[j]) for j in joints)
        left, right = d.joint(names.REAR_WHEEL_JOINT_LEFT), d.joint(names.REAR_WHEEL_JOINT_RIGHT)
        self.qpos = (left.qpos, right.qpos)

    def constraint_torques(self, rows: range, kind: int, ids: tuple[int, ...]) -> list[float]:
        """Forces of the constraint rows of ``kind`` on ``ids`` (wheel dofs or locks) [N m];
        their Jacobian row is +1 on the wheel dof, so each force is the torque on that wheel."""
        d = self.data
        torques = [0.0, 0.0]
        for row in rows:
            if int(d.efc_type[row]) == kind:
                for side, ident in enumerate(ids):
                    if int(d.efc_id[row]) == ident:
                        torques[side] += float(d.efc_force[row])
        return torques


class ViscousActuation:
    """The paper's viscous brake in MuJoCo: damper controls and the holding locks."""

    def __init__(self, brake: ViscousBrake, wheels: _Wheels) -> None:
        self.brake, self.wheels = brake, wheels
        # The damper's gain is [0, 0, -kv]: kv = b_max (walker_params_from_model reads it).
        for act in wheels.actuators:
            wheels.model.actuator_gainprm[act, 2] = -brake.b_max
        self.held = False

    def targets(self, command: BrakeCommand) -> tuple[float, float]:
        """The levels the brakes chase under ``command`` (the locks hold separately)."""
        return command.level_left, command.level_right

    def reset(self) -> None:
        for hold in self.wheels.holds:
            self.wheels.data.eq_active[hold] = 0
        self.held = False

    def hold(self, engage: bool) -> None:
        """Engage the locks at the wheels' current angles: eq_data[0] = alpha - alpha_0, so
        that the constraint alpha - alpha_0 = eq_data[0] holds each wheel where it is."""
        w, d = self.wheels, self.wheels.data
        if engage and not self.held:
            for hold, qpos, qpos0 in zip(w.holds, w.qpos, w.qpos0, strict=True):
                w.model.eq_data[hold, 0] = float(qpos[0]) - qpos0
                d.eq_active[hold] = 1
        elif self.held and not engage:
            for hold in w.holds:
                d.eq_active[hold] = 0
        self.held = engage

    def apply(self, levels: tuple[float, float]) -> None:
        d = self.wheels.data
        d.ctrl[self.wheels.actuators[0]] = levels[0]
        d.ctrl[self.wheels.actuators[1]] = levels[1]

    def torques(self, w_l: float, w_r: float) -> list[float]:
        """The damper law -ctrl b_max alpha' plus, while held, the locks' constraint forces
        (equality rows come first in the efc arrays; d.ne counts them) [N m]."""
        d, acts, b_max = self.wheels.data, self.wheels.actuators, self.brake.b_max
        tau = [
            _damper(float(d.ctrl[acts[0]]), b_max, w_l),
            _damper(float(d.ctrl[acts[1]]), b_max, w_r),
        ]
        if self.held:
            lock = self.wheels.constraint_torques(
                range(d.ne), int(mujoco.mjtConstraint.mjCNSTR_EQUALITY), self.wheels.holds
            )
            tau = [tau[0] + lock[0], tau[1] + lock[1]]
        return tau


class FrictionActuation:
    """The friction brake in MuJoCo: the rear wheel dofs' frictionloss."""

    def __init__(self, brake: FrictionBrake, wheels: _Wheels) -> None:
        self.brake, self.wheels = brake, wheels
        if np.any(wheels.model.dof_frictionloss[list(wheels.dofs)]):
            raise InvalidParameter("the rear wheel joints must have no frictionloss of their own")

    def targets(self, command: BrakeCommand) -> tuple[float, float]:
        """``hold`` is level 1 on both wheels: the friction brake holds by itself."""
        if command.hold:
            return 1.0, 1.0
        return command.level_left, command.level_right

    def reset(self) -> None:
        self.apply((0.0, 0.0))

    def hold(self, engage: bool) -> None:
        """Nothing to engage: holding is the full level (:meth:`targets`)."""

    def apply(self, levels: tuple[float, float]) -> None:
        m, torque_max = self.wheels.model, self.brake.torque_max
        for dof, level in zip(self.wheels.dofs, levels, strict=True):
            m.dof_frictionloss[dof] = level * torque_max
        d = self.wheels.data
        d.ctrl[self.wheels.actuators[0]] = 0.0
        d.ctrl[self.wheels.actuators[1]] = 0.0

    def torques(self, w_l: float, w_r: float) -> list[float]:
        """The efc_force of the wheel dofs' friction rows: -capacity sgn(alpha') while slipping,
        the holding torque at rest [N m]."""
        d = self.wheels.data
        return self.wheels.constraint_torques(
            range(d.ne, d.ne + d.nf),
            int(mujoco.mjtConstraint.mjCNSTR_FRICTION_DOF),
            self.wheels.dofs,
        )


Actuation = ViscousActuation | FrictionActuation
ACTUATIONS: dict[type[BrakeModel], type[ViscousActuation] | type[FrictionActuation]] = {
    ViscousBrake: ViscousActuation,
    FrictionBrake: FrictionActuation,
}
"""How each brake model kind acts in MuJoCo, by the model's type."""


class MujocoPlant:
    """The walker of ``models/scene.xml`` behind the :class:`~friwalk_mj.plant.Plant` protocol.

    ``model`` and ``data`` are exposed for read-only use (logging, sensors); write inputs only
    through :meth:`set_brakes` and :meth:`apply_handle_forces`.
    """

    def __init__(
        self,
        model_path: Path | None = None,
        brake: BrakeModel | None = None,
        walker: WalkerSpec | None = None,
    ) -> None:
        """Compile the scene (with ``walker``'s payload, floor and slope) and set up the brake.

        Args:
            model_path: MJCF scene (default ``walker.scene``, the packaged scene).
            brake: brake model; None = viscous with the MJCF's b_max (damper kv).
            walker: the walker spec; None = the MJCF as written.

        Raises:
            InvalidParameter: a brake model kind without a MuJoCo actuation, or a model without
                the walker's names.
        """
        obj = mujoco.mjtObj
        self._walker = walker if walker is not None else WalkerSpec()
        scene = self._walker.scene if model_path is None else model_path
        self._model = load_model(scene, self._walker)
        # Fail loudly instead of MuJoCo's silent reset to qpos0 on a NaN or huge state.
        self._model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET
        m = self._model
        self._data = mujoco.MjData(m)
        d = self._data
        self._wheels = _Wheels(m, d)
        if brake is None:
            brake = ViscousBrake(b_max=walker_params_from_model(m).b_max)
        try:
            actuation = ACTUATIONS[type(brake)]
        except KeyError:
            raise InvalidParameter(
                f"no MuJoCo actuation for brake model {type(brake).__name__}"
            ) from None
        self._brake = brake
        self._actuation: Actuation = actuation(brake, self._wheels)  # type: ignore[arg-type]
        self._driver = BrakeDriver(self._actuation, brake.time_constant, float(m.opt.timestep))
        self._params = walker_params_from_model(m)
        self._tip_angle = tip_over_angle(m)
        self._cos_tip = math.cos(self._tip_angle)

        def ident(kind: mujoco.mjtObj, name: str) -> int:
            index = mujoco.mj_name2id(m, kind, name)
            if index < 0:
                raise InvalidParameter(f"model has no {kind.name} named {name!r}")
            return index

        self._chassis = ident(obj.mjOBJ_BODY, names.CHASSIS_BODY)
        self._home = ident(obj.mjOBJ_KEY, names.HOME_KEYFRAME)
        self._axle_site = ident(obj.mjOBJ_SITE, names.AXLE_MID_SITE)
        if m.site_bodyid[self._axle_site] != self._chassis or np.any(m.site_pos[self._axle_site]):
            raise InvalidParameter(
                f"site {names.AXLE_MID_SITE!r} must be at the chassis body origin"
            )
        self._handle_sites = (
            ident(obj.mjOBJ_SITE, names.HANDLE_SITE_LEFT),
            ident(obj.mjOBJ_SITE, names.HANDLE_SITE_RIGHT),
        )

        # Views into data (stable for the life of data).
        root = d.joint(names.ROOT_JOINT)
        self._root_qpos = root.qpos  # x, y, z, qw, qx, qy, qz (world)
        self._chassis_xmat = d.xmat[self._chassis]
        # Addresses for truth(), which reads qpos, qvel and sensordata each as one list (a C
        # call each, not a float() per value): the wheels', the casters' swivels and the rear
        # wheels' touch sensors (load_model adds them: their normal loads [N]).
        jnt = m.joint(names.ROOT_JOINT).id
        self._root_q, self._root_v = int(m.jnt_qposadr[jnt]), int(m.jnt_dofadr[jnt])
        self._wheel_q = tuple(int(m.jnt_qposadr[m.dof_jntid[dof]]) for dof in self._wheels.dofs)
        self._swivel_q = tuple(
            int(m.jnt_qposadr[m.joint(name).id])
            for name in (names.CASTER_SWIVEL_JOINT_LEFT, names.CASTER_SWIVEL_JOINT_RIGHT)
        )
        self._load_adr = tuple(
            int(m.sensor_adr[m.sensor(name).id])
            for name in (names.REAR_LOAD_SENSOR_LEFT, names.REAR_LOAD_SENSOR_RIGHT)
        )
        self._wrench = d.xfrc_applied[self._chassis]
        for site in self._handle_sites:
            if m.site_bodyid[site] != self._chassis:
                raise InvalidParameter("the handle sites must be on the chassis body")
        # Handle points relative to the chassis centre of mass, in the chassis frame [m].
        com = m.body_ipos[self._chassis]
        self._handle_arms = tuple(
            tuple(float(v) for v in m.site_pos[s] - com) for s in self._handle_sites
        )
        self._warnings = d.warning.number
        # Rear wheel centres in the chassis frame [m] and their radius, for the contact slip.
        self._wheel_centres = tuple(
            tuple(float(v) for v in m.body_pos[m.jnt_bodyid[m.dof_jntid[dof]]])
            for dof in self._wheels.dofs
        )
        if any(m.body_parentid[m.jnt_bodyid[m.dof_jntid[dof]]] != self._chassis
               for dof in self._wheels.dofs):  # fmt: skip
            raise InvalidParameter("the rear wheels must be children of the chassis body")

        self._truth_layout = (
            self._root_q, self._root_v, self._wheels.dofs, self._wheel_q, self._swivel_q,
            self._load_adr, self._wheels.actuators, self._wheel_centres, self._params.r,
        )  # fmt: skip
        self._home_quat = np.zeros(4)
        self._quat = np.zeros(4)
        self._forces = HandleForces()
        self._tau_h = (0.0, 0.0)
        self.reset(Pose(0.0, 0.0, 0.0))

    @property
    def params(self) -> WalkerParams:
        """Walker parameters read from the compiled model (see ``walker_params_from_model``)."""
        return self._params

    @property
    def brake(self) -> BrakeModel:
        """The brake model (what ``BrakeCommand.level`` means)."""
        return self._brake

    @property
    def walker(self) -> WalkerSpec:
        """The walker compiled into the model."""
        return self._walker

    @property
    def physics_step(self) -> float:
        """MuJoCo timestep [s]."""
        return float(self._model.opt.timestep)

    @property
    def model(self) -> mujoco.MjModel:
        """The compiled model (this plant's own copy)."""
        return self._model

    @property
    def data(self) -> mujoco.MjData:
        """The simulation state (this plant's own).

        After ``advance`` its derived fields (xpos, sensordata, actuator_force, efc_force)
        describe the start of the last physics step, as ``mj_step`` leaves them; qpos and qvel
        are current. Call ``mujoco.mj_forward`` on it to bring the derived fields up to date.
        """
        return self._data

    def reset(self, pose: Pose) -> None:
        """Home keyframe (at rest, wheels on the floor, all joints zero), moved to ``pose``.

        The chassis orientation is q = q_z(theta) * q_home (yaw about world z on top of the
        settled home pitch); its origin, the axle mid-point, is put at (x, y) at home height.
        Time, inputs and warning counters are zero and all brakes released.
        """
        m, d = self._model, self._data
        self._actuation.reset()
        self._driver.reset()
        mujoco.mj_resetDataKeyframe(m, d, self._home)
        self._home_quat[:] = self._root_qpos[3:7]
        yaw = np.array([math.cos(pose.theta / 2.0), 0.0, 0.0, math.sin(pose.theta / 2.0)])
        mujoco.mju_mulQuat(self._quat, yaw, self._home_quat)
        self._root_qpos[0] = pose.x
        self._root_qpos[1] = pose.y
        self._root_qpos[3:7] = self._quat
        self._forces = HandleForces()
        self._tau_h = (0.0, 0.0)
        mujoco.mj_forward(m, d)

    def set_brakes(self, command: BrakeCommand) -> None:
        """Apply a brake command until the next call: the actuation's levels (through the
        brake's lag) and, for the viscous brake, its holding locks."""
        self._driver.command(command)

    def apply_handle_forces(self, forces: HandleForces) -> None:
        """Hold the person's body-frame handle forces (F_x, F_y) [N] until the next call."""
        self._forces = forces
        self._tau_h = handle_forces_to_wheel_torques(forces.left, forces.right, self._params)

    def advance(self, n_steps: int) -> None:
        """Step ``n_steps`` physics steps in MuJoCo's C loop with the held inputs.

        The body-frame handle forces F_b become world forces F_w = R F_b at the handle sites (R
        from the current quaternion) and enter as one wrench on the chassis about its centre of
        mass, ``xfrc_applied`` = (sum F_w, sum (R a) x F_w) with a the handle's arm from the
        centre of mass: the same generalised force as J_p^T F_w at each handle, constant over
        the call.

        Raises:
            PhysicsError: on any MuJoCo warning (e.g. NaN or huge qpos/qvel/qacc), a
                non-finite state, or a chassis tilted beyond the static tip-over angle
                (``tip_over_angle``; the walker has fallen), naming the simulated time and what.
        """
        t_start = self.begin_advance(n_steps)
        m, d = self._model, self._data
        if self._driver.instant:
            mujoco.mj_step(m, d, nstep=n_steps)
        else:  # the applied level changes every physics step
            for _ in range(n_steps):
                self._driver.step()
                mujoco.mj_step(m, d)
        self.end_advance(t_start)

    @property
    def lagged(self) -> bool:
        """Whether the brakes have a lag, so that the applied level changes every physics step
        (:meth:`brake_step` before each; else the inputs are constant over ``advance``)."""
        return not self._driver.instant

    @property
    def reads_constraints(self) -> bool:
        """Whether :meth:`truth` reads the last step's constraint forces (``efc_force``): the
        friction brake's always, the viscous brake's while its locks hold. The rear loads come
        from the touch sensors (``sensordata``), not from the contacts."""
        return isinstance(self._actuation, FrictionActuation) or self._actuation.held

    @property
    def tip_check(self) -> tuple[int, float]:
        """(chassis body id, cos of the static tip-over angle): :meth:`end_advance` reports a
        tipped walker when ``data.xmat[chassis, 8]`` (R_zz) is below the cosine."""
        return self._chassis, self._cos_tip

    def brake_step(self) -> None:
        """Advance the brake lag one physics step and apply its level (lagged brakes only)."""
        self._driver.step()

    def begin_advance(self, n_steps: int) -> float:
        """The part of :meth:`advance` before the physics: the handle wrench written into
        ``data.xfrc_applied``; returns the start time for :meth:`end_advance`. For an engine
        that steps ``data`` itself (``friwalk_mj.batch``), as ``advance`` does."""
        if n_steps < 1:
            raise InvalidParameter(f"n_steps must be >= 1, got {n_steps!r}")
        t_start = float(self._data.time)
        # The chassis rotation R from its quaternion (qpos is current; xmat lags a step).
        q = self._root_q
        _, _, _, qw, qx, qy, qz = self._data.qpos[q : q + 7].tolist()
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = _rotation(qw, qx, qy, qz)
        # The wrench about the chassis centre of mass: sum of F_w and (R arm) x F_w, F_w = R F_b.
        down = self._forces.down
        fx = fy = fz = tx = ty = tz = 0.0
        for (f_x, f_y), (ax, ay, az) in zip(
            (self._forces.left, self._forces.right), self._handle_arms, strict=True
        ):
            wx = r00 * f_x + r01 * f_y
            wy = r10 * f_x + r11 * f_y
            wz = r20 * f_x + r21 * f_y - down
            px = r00 * ax + r01 * ay + r02 * az
            py = r10 * ax + r11 * ay + r12 * az
            pz = r20 * ax + r21 * ay + r22 * az
            fx, fy, fz = fx + wx, fy + wy, fz + wz
            tx += py * wz - pz * wy
            ty += pz * wx - px * wz
            tz += px * wy - py * wx
        wrench = self._wrench
        wrench[0], wrench[1], wrench[2], wrench[3], wrench[4], wrench[5] = fx, fy, fz, tx, ty, tz
        return t_start

    def end_advance(self, t_start: float) -> None:
        """The part of :meth:`advance` after the physics: PhysicsError on a MuJoCo warning, a
        non-finite state or a tipped walker since ``t_start``."""
        d = self._data
        if self._warnings.any():
            raised = [
                f"{mujoco.mjtWarning(i).name} x{int(n)} (index {int(d.warning.lastinfo[i])}: "
                f"{mujoco.mju_warningText(i, int(d.warning.lastinfo[i]))})"
                for i, n in enumerate(self._warnings)
                if n
            ]
            raise PhysicsError(
                f"MuJoCo warning between t = {t_start:.4f} s and t = {d.time:.4f} s: "
                + "; ".join(raised)
            )
        if not math.isfinite(float(np.dot(d.qpos, d.qpos)) + float(np.dot(d.qvel, d.qvel))):
            bad = [
                f"{field}[{i}]"
                for field, values in (("qpos", d.qpos), ("qvel", d.qvel))
                for i in np.flatnonzero(~np.isfinite(values))
            ]
            raise PhysicsError(f"non-finite state at t = {d.time:.4f} s: {', '.join(bad)}")
        # R_zz = cos(tilt) of the chassis (kinematics of the last step's start).
        if self._chassis_xmat[8] < self._cos_tip:
            tilt = math.degrees(math.acos(max(-1.0, min(1.0, float(self._chassis_xmat[8])))))
            raise PhysicsError(
                f"walker tipped over between t = {t_start:.4f} s and t = {d.time:.4f} s: "
                f"tilt {tilt:.1f} deg beyond the static tip-over angle "
                f"{math.degrees(self._tip_angle):.1f} deg"
            )

    batch_from: ClassVar[int] = 32
    """The fewest plants of one truth layout for which a batched engine reads their truths by
    :meth:`truth_batch` rather than one by one: inside the batched loop the truth stage cost
    29.5-31.6, 13.2-14.3 and 9.4-9.7 us per walker-tick with it at N = 8, 32 and 128 against
    14.5-15.9, 13.8-15.0 and 14.2-16.5 us by :meth:`truth` (``bench_batch``'s
    ``batch.truth_stage_us``, two runs): a fixed ~0.13 ms per call and ~8 us per plant."""

    @property
    def truth_layout(self) -> tuple[object, ...] | None:
        """What :meth:`truth_batch` needs to be equal for plants it computes together: the
        addresses it reads in ``qpos``, ``qvel`` and ``sensordata``, the rear wheels' centres and
        radius; None for a plant :meth:`truth_batch` does not compute (one that reads
        constraint forces: :attr:`reads_constraints`)."""
        return None if self.reads_constraints else self._truth_layout

    @classmethod
    @np.errstate(all="ignore")  # Python's floats overflow to inf without a word; so do these
    def truth_batch(
        cls,
        plants: Sequence[MujocoPlant],
        time: np.ndarray,
        qpos: np.ndarray,
        qvel: np.ndarray,
        sensordata: np.ndarray,
        ctrl: np.ndarray,
    ) -> list[GroundTruth]:
        """:meth:`truth` of N plants of one :attr:`truth_layout` at once, from their states as
        arrays, row k plant k's (``time`` (N,), ``qpos`` (N, nq), ``qvel`` (N, nv),
        ``sensordata`` (N, nsensordata), ``ctrl`` (N, nu): what its ``data`` holds, as a batch
        of simulations does): the same truths, to the bit. :meth:`truth`'s operations in the same
        order on (N,) arrays, the heading's ``atan2`` and its cosine and sine from ``math`` per
        element.

        Raises:
            InvalidParameter: plants without a layout, or of different layouts.
        """
        if not plants:
            return []
        first = plants[0]
        layout = first.truth_layout
        if layout is None or any(plant.truth_layout != layout for plant in plants):
            layouts = {plant.truth_layout for plant in plants}
            raise InvalidParameter(
                "truth_batch computes plants of one truth_layout (none that reads constraint "
                f"forces); got {len(layouts)} layouts"
            )
        q, v = first._root_q, first._root_v
        x, y = qpos[:, q], qpos[:, q + 1]
        dof_l, dof_r = first._wheels.dofs
        w_l, w_r = qvel[:, dof_l], qvel[:, dof_r]
        theta, speed, omega, lateral, slip_l, slip_r = _motion(
            tuple(qpos[:, q + 3 : q + 7].T),
            tuple(qvel[:, v : v + 6].T),
            (w_l, w_r),
            first._wheel_centres,
            first._params.r,
            _EXACT,
        )
        act_l, act_r = first._wheels.actuators
        b_max = np.array([plant._brake.b_max for plant in plants])  # type: ignore[attr-defined]
        tau_l, tau_r = _damper(ctrl[:, act_l], b_max, w_l), _damper(ctrl[:, act_r], b_max, w_r)
        (angle_l, angle_r), (swivel_l, swivel_r) = first._wheel_q, first._swivel_q
        load_l, load_r = first._load_adr
        columns = (
            time, x, y, theta, speed, omega, qpos[:, angle_l], qpos[:, angle_r],
            w_l, w_r, tau_l, tau_r, lateral, slip_l, slip_r,
            qpos[:, swivel_l], qpos[:, swivel_r], sensordata[:, load_l], sensordata[:, load_r],
        )  # fmt: skip
        out = []
        rows = zip(*(col.tolist() for col in columns), strict=True)
        for plant, (t, x_, y_, th, *rest) in zip(plants, rows, strict=True):
            v_, om, a_l, a_r, s_l, s_r, b_l, b_r, lat, sl_l, sl_r, c_l, c_r, l_l, l_r = rest
            fields = (
                t, Pose(x_, y_, th), v_, om, a_l, a_r, s_l, s_r, *plant._tau_h, b_l, b_r,
                *plant._driver.levels, lat, sl_l, sl_r, c_l, c_r, l_l, l_r,
            )  # fmt: skip
            out.append(GroundTruth(*fields))
        return out

    def truth(self) -> GroundTruth:
        """The state at ``data.time``, copied.

        Pose of the ``axle_mid`` site: x, y [m] and theta = atan2(R_10, R_00), the heading of the
        body x axis, wrapped to (-pi, pi] [rad], all from the free joint's qpos (current; the
        derived xpos/xmat lag a step after ``mj_step``, and no ``mj_forward`` is spent here).
        v, lateral_slip: the free joint's world linear velocity (of the chassis origin, the axle
        mid-point) on the heading (cos theta, sin theta) and on its left normal [m/s]; omega:
        the world-z component R w_body of its body-frame angular velocity [rad/s]. tau_h from the
        held handle forces by the handle-force map. tau_b: the brake actuation's torques
        (:meth:`ViscousActuation.torques`, :meth:`FrictionActuation.torques`) [N m]; the brake
        levels: the levels the brakes have reached after the lag (``BrakeLag.levels``).
        slip_left, slip_right: each rear wheel's contact slip (:func:`_motion`). rear_load:
        each rear wheel's touch sensor, the sum of the normal forces of its
        contacts at the start of the last physics step (``mj_contactForce``'s first row) [N].
        """
        d = self._data
        qpos, qvel = d.qpos.tolist(), d.qvel.tolist()
        q, v = self._root_q, self._root_v
        x, y, _, qw, qx, qy, qz = qpos[q : q + 7]
        dof_l, dof_r = self._wheels.dofs
        w_l, w_r = qvel[dof_l], qvel[dof_r]
        theta, speed, omega, lateral, slip_l, slip_r = _motion(
            (qw, qx, qy, qz), qvel[v : v + 6], (w_l, w_r), self._wheel_centres, self._params.r,
            _MATH,
        )  # fmt: skip
        tau_b = self._actuation.torques(w_l, w_r)
        levels = self._driver.levels
        loads = d.sensordata.tolist()
        load_l, load_r = self._load_adr
        angle_l, angle_r = self._wheel_q
        swivel_l, swivel_r = self._swivel_q
        return GroundTruth(
            t=float(d.time),
            pose=Pose(x, y, theta),
            v=speed,
            omega=omega,
            wheel_angle_left=qpos[angle_l],
            wheel_angle_right=qpos[angle_r],
            wheel_speed_left=w_l,
            wheel_speed_right=w_r,
            tau_h_left=self._tau_h[0],
            tau_h_right=self._tau_h[1],
            tau_b_left=tau_b[0],
            tau_b_right=tau_b[1],
            brake_level_left=levels[0],
            brake_level_right=levels[1],
            lateral_slip=lateral,
            slip_left=slip_l,
            slip_right=slip_r,
            caster_swivel_left=qpos[swivel_l],
            caster_swivel_right=qpos[swivel_r],
            rear_load_left=loads[load_l],
            rear_load_right=loads[load_r],
        )
