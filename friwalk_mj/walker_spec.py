"""Which walker a run simulates: its MJCF, what it carries and the floor it rolls on.

Plain data (no MuJoCo): the scenario schema imports it, and both plants realise it, MuJoCo by
editing the MJCF before compiling it (``friwalk_mj.model.load_model``), the ideal plant through
:func:`with_payload` and the slope force.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass
from pathlib import Path

from friwalk_mj.controllers.validation import InvalidParameter, in_range, positive
from friwalk_mj.controllers.walker import GRAVITY, WalkerParams
from friwalk_mj.models import SCENE_XML
from friwalk_mj.plugins import from_folder

PACKAGED_MODEL = "friwalk"
"""``WalkerSpec.model`` naming the walker shipped with the package (``models/scene.xml``)."""

# A rollator carries shopping, not a second person [kg]; beyond this the frame is overloaded.
MAX_PAYLOAD = 100.0
# Wheelchair ramps are at most 1:12 (0.083 rad); 0.3 rad (17 degrees) is beyond any a walker
# user is sent down, and keeps the tipped-over check meaningful.
MAX_SLOPE = 0.3
# Payload positions within a rollator's footprint [m].
PAYLOAD_REACH = 1.0
# Caster trail [m]: from 0 (the swivel axis through the wheel's hub: no aligning moment) to
# two caster-wheel radii (0.15 m for the packaged 0.075 m casters), beyond which the fork is a
# trailer arm, not a caster. Rollator casters trail 2 to 6 cm. A negative trail (the wheel ahead
# of its swivel) is unstable and is refused.
MAX_CASTER_TRAIL = 0.15


@dataclass(frozen=True)
class WalkerSpec:
    """The walker of a scenario: its MJCF and what varies from run to run.

    Attributes:
        model: ``"friwalk"`` for the packaged walker, or the path of an MJCF scene file that
            uses the same names (``friwalk_mj.model`` lists them). A relative path is taken
            from the current folder (from a scenario file, from that file's folder:
            :func:`absolute_model`) and kept as an absolute one, so the walker is the same
            file wherever its run is run again from.
        payload_mass: a point mass carried by the chassis (shopping, a bag on the seat) [kg].
            0 adds nothing.
        payload_x: its position ahead of the rear-axle mid-point, body x [m] (0.2: over the seat).
        payload_z: its height above the rear axle [m] (0.35: on the seat). It does not enter
            the ideal plant (planar) but moves MuJoCo's centre of mass up (load transfer, tipping).
        floor_friction: Coulomb friction coefficient of the wheel/floor contacts (MuJoCo only:
            the ideal plant never slips) [-].
        slope: floor inclination [rad]: gravity gets a component g sin(slope) along world +x
            (downhill is +x) and g cos(slope) into the floor. MuJoCo: the gravity vector is
            tilted; ideal plant: the force m_body g sin(slope) on the centre of mass and its yaw
            moment about the axle mid-point.
        caster_trail: how far each front caster's wheel hub trails its swivel axis [m]; None
            keeps the MJCF's (0.04 m in the packaged walker). MuJoCo only (the ideal plant has no
            casters), but the caster wheels' mass moves with it, so both plants' centre of mass
            and yaw inertia follow (``friwalk_mj.model.walker_params``).

    Raises:
        InvalidParameter: naming the field, for a value outside its range (payload in
            [0, 100] kg within 1 m of the axle, friction in (0, 10], |slope| <= 0.3 rad,
            caster trail in [0, 0.15] m) or a model file that does not exist.
    """

    model: str = PACKAGED_MODEL
    payload_mass: float = 0.0
    payload_x: float = 0.2
    payload_z: float = 0.35
    floor_friction: float = 1.0
    slope: float = 0.0
    caster_trail: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.model, str) or not self.model:
            raise InvalidParameter(f"walker.model must be a file name, got {self.model!r}")
        given, model = self.model, absolute_model(self.model)
        if model != PACKAGED_MODEL and not Path(model).is_file():
            where = repr(model) if given == model else f"{given!r} at {model}"
            raise InvalidParameter(
                f"walker.model: no MJCF file {where} (use {PACKAGED_MODEL!r} for the "
                "packaged walker)"
            )
        object.__setattr__(self, "model", model)
        in_range("walker", "payload_mass", self.payload_mass, 0.0, MAX_PAYLOAD, "kg")
        in_range("walker", "payload_x", self.payload_x, -PAYLOAD_REACH, PAYLOAD_REACH, "m")
        in_range("walker", "payload_z", self.payload_z, -PAYLOAD_REACH, PAYLOAD_REACH, "m")
        if positive("walker", "floor_friction", self.floor_friction) > 10.0:
            raise InvalidParameter(
                f"walker.floor_friction must lie in (0, 10], got {self.floor_friction!r}"
            )
        in_range("walker", "slope", self.slope, -MAX_SLOPE, MAX_SLOPE, "rad")
        if self.caster_trail is not None:
            in_range("walker", "caster_trail", self.caster_trail, 0.0, MAX_CASTER_TRAIL, "m")

    @property
    def scene(self) -> Path:
        """The MJCF scene file to compile."""
        return SCENE_XML if self.model == PACKAGED_MODEL else Path(self.model)

    @property
    def gravity(self) -> tuple[float, float, float]:
        """The world gravity vector g (sin slope, 0, -cos slope) [m/s^2]."""
        return (GRAVITY * math.sin(self.slope), 0.0, -GRAVITY * math.cos(self.slope))

    @property
    def nominal(self) -> WalkerSpec:
        """The same walker without payload, on a level dry floor: what its on-board computer
        assumes (it knows its own frame, casters included, not what is in its basket or the
        floor)."""
        return WalkerSpec(model=self.model, caster_trail=self.caster_trail)


def absolute_model(model: str, folder: str | os.PathLike[str] | None = None) -> str:
    """``WalkerSpec.model`` with a relative file path taken from ``folder`` (the current folder
    when None); ``"friwalk"`` (the packaged walker) and an absolute path as they are."""
    if not isinstance(model, str) or not model or model == PACKAGED_MODEL:
        return model
    return from_folder(model, folder)


def with_payload(params: WalkerParams, walker: WalkerSpec) -> WalkerParams:
    """The walker ``params`` carrying ``walker``'s payload (a point mass), for the ideal plant.

    m_body' = m_body + m_p, a' = (m_body a + m_p x_p) / m_body', J_body' = J_body + m_p x_p^2
    (point mass on the centre line, parallel axis about the axle mid-point); r, d, b_w, b_max,
    J_w and the handles are unchanged. This is what MuJoCo compiles for the same walker
    (checked in tests/test_variations.py). A zero payload returns ``params`` itself.
    """
    if walker.payload_mass == 0.0:
        return params
    m_p, x_p = walker.payload_mass, walker.payload_x
    m_body = params.m_body + m_p
    return dataclasses.replace(
        params,
        m_body=m_body,
        a=(params.m_body * params.a + m_p * x_p) / m_body,
        J_body=params.J_body + m_p * x_p * x_p,
    )
