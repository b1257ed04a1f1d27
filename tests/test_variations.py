"""Walker specs (payload, floor friction, slope: ``WalkerSpec``) on both plants."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from friwalk_mj import model as names
from friwalk_mj.controllers.brakes import FrictionBrake
from friwalk_mj.controllers.validation import InvalidParameter
from friwalk_mj.model import (
    home_data,
    load_model,
    physics_step,
    walker_params,
    walker_params_from_model,
)
from friwalk_mj.models import SCENE_XML
from friwalk_mj.mujoco_plant import MujocoPlant
from friwalk_mj.plant import BrakeCommand, HandleForces
from friwalk_mj.unicycle import UnicyclePlant
from friwalk_mj.walker_spec import GRAVITY, WalkerSpec, with_payload

TICK = 5  # physics steps per 10 ms control period
STEP = physics_step()  # the MJCF's timestep, which the ideal plant integrates with too
PAYLOAD = WalkerSpec(payload_mass=5.0, payload_x=0.2, payload_z=0.35)


def roll(plant, seconds: float) -> None:
    for _ in range(round(seconds / (plant.physics_step * TICK))):
        plant.advance(TICK)


@pytest.fixture(scope="module")
def base():
    return walker_params_from_model(load_model())


@pytest.mark.parametrize(
    ("field", "bad"),
    [
        ("payload_mass", -1.0),
        ("payload_mass", math.nan),
        ("payload_mass", 100.5),  # beyond a rollator's load
        ("payload_x", math.inf),
        ("payload_x", 1.5),  # outside the footprint
        ("payload_z", math.nan),
        ("payload_z", -1.5),
        ("floor_friction", 0.0),
        ("floor_friction", math.inf),
        ("floor_friction", 10.5),
        ("slope", math.pi / 2),
        ("slope", -0.31),
        ("slope", math.nan),
        ("model", "no/such/scene.xml"),
        ("model", ""),
    ],
)
def test_walker_spec_is_validated(field: str, bad: object) -> None:
    with pytest.raises(ValueError, match=rf"walker\.{field}"):
        WalkerSpec(**{field: bad})


def test_walker_spec_accepts_its_physical_ranges_and_names_its_scene() -> None:
    """The bounds themselves are allowed: 100 kg within 1 m, friction 10, |slope| 0.3 rad."""
    for slope in (-0.3, 0.3):
        WalkerSpec(payload_mass=100.0, payload_x=-1.0, payload_z=1.0, floor_friction=10.0,
                   slope=slope)  # fmt: skip
    assert WalkerSpec().model == "friwalk" and WalkerSpec().scene == SCENE_XML
    assert WalkerSpec(model=str(SCENE_XML)).scene == SCENE_XML
    heavy = WalkerSpec(payload_mass=5.0, floor_friction=0.3, slope=0.1)
    assert heavy.nominal == WalkerSpec()


def test_default_walker_spec_is_the_plain_model() -> None:
    plain, varied = load_model(), load_model(walker=WalkerSpec())
    assert plain.nbody == varied.nbody
    for field in ("body_mass", "body_inertia", "geom_friction", "dof_damping", "qpos0"):
        np.testing.assert_array_equal(getattr(plain, field), getattr(varied, field))
    np.testing.assert_array_equal(plain.opt.gravity, varied.opt.gravity)
    np.testing.assert_allclose(plain.opt.gravity, (0.0, 0.0, -GRAVITY), rtol=1e-15)


def test_payload_changes_mass_and_centre_of_mass_as_expected(base) -> None:
    """m_body + m_p, a = (m_body a + m_p x_p)/(m_body + m_p), J_body + m_p x_p^2; both plants."""
    varied = walker_params(PAYLOAD)
    assert varied.m_body == pytest.approx(base.m_body + 5.0, rel=1e-12)
    assert varied.a == pytest.approx((base.m_body * base.a + 5.0 * 0.2) / varied.m_body, rel=1e-9)
    assert varied.J_body == pytest.approx(base.J_body + 5.0 * 0.2**2, rel=1e-9)
    expected = with_payload(base, PAYLOAD)
    for field in ("m_body", "a", "J_body", "J_w", "r", "d", "b_w", "b_max"):
        assert getattr(varied, field) == pytest.approx(getattr(expected, field), rel=1e-9)
    ideal = UnicyclePlant(base, STEP, walker=PAYLOAD)
    assert ideal.params == expected and ideal.walker == PAYLOAD
    mj = MujocoPlant(walker=PAYLOAD)
    assert mj.params == varied and mj.walker == PAYLOAD
    # MuJoCo's joint-space inertia sees the payload: M[lin x, lin x] = m_body.
    model = mj.model
    data = home_data(model)
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)
    root = model.jnt_dofadr[model.joint(names.ROOT_JOINT).id]
    assert full[root, root] == pytest.approx(varied.m_body, rel=1e-12)
    assert model.body(names.PAYLOAD_BODY).mass[0] == 5.0
    assert with_payload(base, WalkerSpec()) is base


def _rear_penetration(plant: MujocoPlant) -> float:
    m, d = plant.model, plant.data
    plant.truth()
    rear = {m.geom(g).id for g in (names.REAR_WHEEL_GEOM_LEFT, names.REAR_WHEEL_GEOM_RIGHT)}
    return max(
        -float(d.contact[i].dist)
        for i in range(d.ncon)
        if int(d.contact[i].geom[0]) in rear or int(d.contact[i].geom[1]) in rear
    )


def test_both_plants_agree_on_a_coast_down_with_payload(base) -> None:
    """Push 5 N per handle for 2 s, then coast for 2 s, with a 5 kg payload.

    Tolerance as in test_friction_brake's roll-down: caster spin inertia mu = 2 I_c/(r_c^2 m)
    changes v by at most mu v_max (push from rest: mu v_inf / e; coast: mu v0 / e) and x by at
    most mu v_inf tau; rolling on r - delta changes both by 3 delta/r. Bounds: twice the sum.
    The payload makes the walker slower to respond (tau = m r^2 / (2 b_w) with m 51 % larger),
    which is what is tested: a walker without payload misses the bound by far.
    """
    mj = MujocoPlant(walker=PAYLOAD)
    ideal = UnicyclePlant(base, STEP, walker=PAYLOAD)
    bare = UnicyclePlant(base, STEP)
    p = ideal.params
    caster = sum(
        float(mj.model.body(b).inertia[1]) / float(mj.model.geom(g).size[0]) ** 2
        for b, g in (
            (names.CASTER_WHEEL_BODY_LEFT, names.CASTER_WHEEL_GEOM_LEFT),
            (names.CASTER_WHEEL_BODY_RIGHT, names.CASTER_WHEEL_GEOM_RIGHT),
        )
    )
    mu = caster / p.m
    rel_r = 3.0 * _rear_penetration(mj) / p.r
    v_inf = 5.0 * p.r**2 / p.b_w
    tau = p.m * p.r**2 / (2 * p.b_w)
    v_tol = 2.0 * (mu / math.e + rel_r) * v_inf
    x_tol = 2.0 * (mu * v_inf * tau + rel_r * 2.0)
    worst_v = worst_x = worst_bare = 0.0
    for plant in (mj, ideal, bare):
        plant.apply_handle_forces(HandleForces((5.0, 0.0), (5.0, 0.0)))
    for k in range(400):
        if k == 200:
            for plant in (mj, ideal, bare):
                plant.apply_handle_forces(HandleForces())
        for plant in (mj, ideal, bare):
            plant.advance(TICK)
        a, b, c = mj.truth(), ideal.truth(), bare.truth()
        worst_v = max(worst_v, abs(a.v - b.v))
        worst_x = max(worst_x, abs(a.pose.x - b.pose.x))
        worst_bare = max(worst_bare, abs(a.v - c.v))
    assert worst_v <= v_tol
    assert worst_x <= x_tol
    assert worst_bare > 5.0 * v_tol
    assert abs(a.pose.y) < 1e-6 and abs(a.pose.theta) < 1e-6


@pytest.mark.parametrize("kind", ["unicycle", "mujoco"])
def test_on_a_slope_the_friction_hold_stays(base, kind: str) -> None:
    """Slope 0.05 rad: gravity takes 0.226 N m per wheel, the hold gives up to 0.5 N m."""
    walker = WalkerSpec(slope=0.05)
    brake = FrictionBrake(torque_max=0.5)
    plant = (
        UnicyclePlant(base, STEP, brake=brake, walker=walker)
        if kind == "unicycle"
        else MujocoPlant(brake=brake, walker=walker)
    )
    plant.set_brakes(BrakeCommand(hold=True))
    roll(plant, 0.5)
    start = plant.truth()
    roll(plant, 1.0)
    end = plant.truth()
    creep = (end.pose.x - start.pose.x) / (end.t - start.t)
    if kind == "unicycle":
        assert creep == 0.0 and end.v == 0.0
    else:
        assert abs(creep) < 1e-4
    torque = base.m_body * GRAVITY * math.sin(0.05) * base.r / 2
    assert end.tau_b_left == pytest.approx(-torque, rel=2e-3)


@pytest.mark.parametrize("kind", ["unicycle", "mujoco"])
def test_on_a_slope_the_viscous_brake_creeps_at_its_limit_speed(base, kind: str) -> None:
    """Both viscous brakes fully on cannot hold: alpha' = tau_g / (b_w + b_max), tau_g = m g sin(s) r/2.

    Ideal within 1e-3 (the transient exp(-t/tau), tau = m r^2 / (2 (b_w + b_max)) = 0.24 s, is
    gone after 3 s); MuJoCo within 1 % (rolling radius, pitch). The viscous lock (``hold``) stays.
    """
    walker = WalkerSpec(slope=0.05)
    plant = (
        UnicyclePlant(base, STEP, walker=walker)
        if kind == "unicycle"
        else MujocoPlant(walker=walker)
    )
    plant.set_brakes(BrakeCommand(1.0, 1.0))
    roll(plant, 3.0)
    truth = plant.truth()
    tau_g = base.m_body * GRAVITY * math.sin(0.05) * base.r / 2
    limit = tau_g / (base.b_w + base.b_max)
    rel = 1e-3 if kind == "unicycle" else 0.01
    assert truth.wheel_speed_left == pytest.approx(limit, rel=rel)
    assert truth.wheel_speed_right == pytest.approx(limit, rel=rel)
    plant.set_brakes(BrakeCommand(hold=True))
    roll(plant, 0.5)
    start = plant.truth()
    roll(plant, 1.0)
    end = plant.truth()
    assert abs(end.pose.x - start.pose.x) < 1e-4


def test_low_floor_friction_makes_the_braked_wheels_slide() -> None:
    """Held rear wheels on a 0.05 rad slope need tan(0.05) / 0.71 = 0.07 friction (71 % of the
    weight on the rear wheels; the casters roll freely): on floor friction 1 the walker stays, on
    0.02 it slides downhill while its wheels do not turn.
    """
    brake = FrictionBrake(torque_max=1.0)
    results = {}
    for mu in (1.0, 0.02):
        plant = MujocoPlant(brake=brake, walker=WalkerSpec(slope=0.05, floor_friction=mu))
        assert plant.model.geom(names.FLOOR_GEOM).friction[0] == mu
        assert plant.model.geom(names.REAR_WHEEL_GEOM_LEFT).friction[0] == mu
        plant.set_brakes(BrakeCommand(hold=True))
        roll(plant, 1.0)
        results[mu] = plant.truth()
    assert abs(results[1.0].v) < 1e-4
    slid = results[0.02]
    assert slid.v > 0.1
    assert abs(slid.wheel_speed_left) < 1e-3 and abs(slid.wheel_speed_right) < 1e-3


def test_slope_tilts_mujoco_gravity() -> None:
    walker = WalkerSpec(slope=0.1)
    model = load_model(walker=walker)
    np.testing.assert_allclose(
        model.opt.gravity, (GRAVITY * math.sin(0.1), 0.0, -GRAVITY * math.cos(0.1)), rtol=1e-15
    )
    assert walker.gravity == pytest.approx(tuple(model.opt.gravity), rel=1e-15)


def test_caster_trail_moves_the_caster_hubs_and_both_plants_follow_the_mass() -> None:
    from friwalk_mj.model import CASTER_SWIVEL_JOINT_LEFT, CASTER_WHEEL_BODY_LEFT

    packaged = walker_params(WalkerSpec())
    assert walker_params(WalkerSpec(caster_trail=0.04)) == packaged  # the MJCF's own trail
    for trail in (0.0, 0.1):
        spec = WalkerSpec(caster_trail=trail)
        model = load_model(spec.scene, spec)
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        swivel = model.joint(CASTER_SWIVEL_JOINT_LEFT)
        axis_x = data.xanchor[swivel.id][0]
        hub_x = data.xpos[model.body(CASTER_WHEEL_BODY_LEFT).id][0]
        assert axis_x - hub_x == pytest.approx(trail, abs=1e-12)
        # The caster wheel moves with the hub and its fork's centre by half as much: the centre
        # of mass moves 2 (m_c + m_f / 2)(0.04 - trail) / m ahead, as the ideal plant (same
        # reader) is told too.
        params = walker_params(spec)
        m_c = float(model.body(CASTER_WHEEL_BODY_LEFT).mass[0])
        m_f = float(model.body(names.CASTER_FORK_BODY_LEFT).mass[0])
        expected = packaged.a + 2 * (m_c + m_f / 2) * (0.04 - trail) / packaged.m_body
        assert params.a == pytest.approx(expected, rel=1e-9)
        assert WalkerSpec(caster_trail=trail).nominal.caster_trail == trail  # its own frame
    for bad in (-0.01, 0.2, float("nan")):
        with pytest.raises(InvalidParameter, match=r"walker\.caster_trail"):
            WalkerSpec(caster_trail=bad)
