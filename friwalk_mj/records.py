"""The per-tick record of a closed-loop run: one named field per series, all in SI units.

The loop makes one :class:`TickRecord` per control tick; metrics, recordings and the series a
run returns are its fields as columns (:data:`SERIES_KEYS`), so this is the one definition of
what a run's time series hold. The controller's own diagnostics (``BrakeAction.diagnostics``,
e.g. the paper controller's virtual target) come beside them as columns
``ctrl_<name>`` (:data:`DIAGNOSTIC_PREFIX`), their names fixed by the first tick.
"""

from __future__ import annotations

import itertools
import math
from typing import NamedTuple


class TickRecord(NamedTuple):
    """One control tick at time ``t``: the plant's truth, what the person and the walker did.

    Truth is read at the start of the tick, before the tick's inputs act; the brake levels and
    forces are the ones applied over the period that starts at ``t``.
    """

    t: float
    """Simulated time of the tick, k dt [s]."""
    x: float
    """Position of the rear-axle mid-point, world x [m] (truth)."""
    y: float
    """Position of the rear-axle mid-point, world y [m] (truth)."""
    theta: float
    """Heading, yaw from world x, in (-pi, pi] [rad] (truth)."""
    v: float
    """Forward speed [m/s] (truth)."""
    omega: float
    """Yaw rate [rad/s] (truth)."""
    wheel_speed_left: float
    """Left rear wheel speed [rad/s] (truth)."""
    wheel_speed_right: float
    """Right rear wheel speed [rad/s] (truth)."""
    tau_h_left: float
    """The person's torque on the left wheel over the coming period [N m] (truth)."""
    tau_h_right: float
    """The person's torque on the right wheel over the coming period [N m] (truth)."""
    tau_b_left: float
    """Left brake torque at ``t`` [N m] (truth; <= 0 while rolling forward)."""
    tau_b_right: float
    """Right brake torque at ``t`` [N m] (truth)."""
    level_left: float
    """Left brake level sent to the brake driver for the coming period, after fault injection."""
    level_right: float
    """Right brake level sent to the brake driver for the coming period, after fault injection."""
    hold: float
    """1 while the holding brake is commanded, else 0."""
    force_left: float
    """Forward force on the left handle [N]."""
    force_right: float
    """Forward force on the right handle [N]."""
    lateral_slip: float
    """Sideways speed of the rear-axle mid-point in the body frame [m/s] (truth)."""
    s: float
    """Arc length of the path point closest to the walker [m]."""
    p: float
    """Along-track error at that point [m]: 0 along the path, and beyond one of its ends how far
    beyond (> 0 past the end, < 0 before the start)."""
    l: float
    """Lateral error at that point, > 0 left of the path [m] (beyond an end, from the end's
    tangent line)."""
    theta_tilde: float
    """Heading error at that point, wrapped to (-pi, pi] [rad]."""
    V: float
    """Comfort function (p^2 + l^2 + theta_tilde^2) / 2 at that point: (l^2 + theta_tilde^2) / 2
    along the path; beyond an end the distance to the end point takes the place of l."""
    est_wheel_speed_left: float
    """The estimator's left wheel speed [rad/s]."""
    est_wheel_speed_right: float
    """The estimator's right wheel speed [rad/s]."""
    est_tau_h_left: float
    """The estimator's human torque on the left wheel [N m]."""
    est_tau_h_right: float
    """The estimator's human torque on the right wheel [N m]."""
    commanded_left: float
    """Left brake level the on-board computer commanded (after its safety monitor)."""
    commanded_right: float
    """Right brake level the on-board computer commanded (after its safety monitor)."""
    applied_left: float
    """Left brake level the brake has reached at ``t`` (after its lag): the driver's feedback."""
    applied_right: float
    """Right brake level the brake has reached at ``t`` (after its lag): the driver's feedback."""
    fault_encoder: float
    """1 while an encoder fault is injected."""
    fault_localisation: float
    """1 while a localisation fault is injected."""
    fault_brake: float
    """1 while a brake fault is injected."""
    fault_push: float
    """1 while a push spike is injected."""
    detected_encoder: float
    """1 while the monitor reports an encoder fault."""
    detected_localisation: float
    """1 while the monitor reports a localisation fault or rejects the fix."""
    detected_brake: float
    """1 while the monitor reports a brake fault."""
    detected_push: float
    """1 while the monitor reports a push spike."""
    degraded: float
    """1 while the guidance is not in control (a sensor fault's release and recovery, or the
    brake-fault response)."""
    pose_rejected: float
    """1 when this tick's localisation fix was rejected (dead reckoning)."""
    slip_left: float = 0.0
    """Speed of the left rear wheel's contact point over the floor [m/s] (truth; 0 when it
    rolls without slipping, always in the ideal plant)."""
    slip_right: float = 0.0
    """Speed of the right rear wheel's contact point over the floor [m/s] (truth)."""
    est_tau_g_left: float = 0.0
    """The estimator's gravity torque on the left wheel [N m] (0: a level floor assumed)."""
    est_tau_g_right: float = 0.0
    """The estimator's gravity torque on the right wheel [N m]."""
    est_slip: float = 0.0
    """1 while the estimator finds the wheels slipping."""
    est_payload_mass: float = 0.0
    """The payload mass the estimator's model carries [kg]."""
    est_payload_x: float = 0.0
    """That payload's position ahead of the rear axle [m]."""
    est_slope: float = 0.0
    """The floor inclination the estimator finds, whatever its direction [rad]."""
    wheel_angle_left: float = 0.0
    """Left rear wheel angle about its axle, from 0 at the start [rad] (truth; the ideal plant
    integrates it from the wheel speed)."""
    wheel_angle_right: float = 0.0
    """Right rear wheel angle about its axle, from 0 at the start [rad] (truth)."""
    caster_swivel_left: float = 0.0
    """Left front caster's swivel angle, 0 trailing straight behind its axis, > 0 turned left
    [rad] (truth; always 0 in the ideal plant, which has no casters)."""
    caster_swivel_right: float = 0.0
    """Right front caster's swivel angle [rad] (truth; always 0 in the ideal plant)."""
    rear_load_left: float = math.nan
    """The floor's normal force on the left rear wheel [N] (truth, from the last physics step:
    the wheel's touch sensor, the sum of its contacts' normal forces; 0 while the wheel is off
    the floor; NaN in the ideal plant, which has no contacts)."""
    rear_load_right: float = math.nan
    """The floor's normal force on the right rear wheel [N] (truth; NaN in the ideal plant)."""


SERIES_KEYS: tuple[str, ...] = TickRecord._fields
"""The column names of a run's series, in order (the controller's diagnostics follow)."""

DIAGNOSTIC_PREFIX = "ctrl_"
"""Prefix of the columns of the controller's diagnostics."""


def column_docs() -> dict[str, str]:
    """Each :class:`TickRecord` column's documentation (the string under its field), by name."""
    import ast
    import inspect

    tree = ast.parse(inspect.getsource(TickRecord))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs: dict[str, str] = {}
    for field, doc in itertools.pairwise(body):
        if (
            isinstance(field, ast.AnnAssign)
            and isinstance(field.target, ast.Name)
            and isinstance(doc, ast.Expr)
            and isinstance(doc.value, ast.Constant)
            and isinstance(doc.value.value, str)
        ):
            docs[field.target.id] = " ".join(doc.value.value.split())
    return docs


def column_unit(doc: str) -> str:
    """The SI unit a column's documentation gives in brackets (``[m/s]``), else ``-``."""
    import re

    units = re.findall(r"\[([^\]]+)\]", doc)
    return units[0] if units else "-"
