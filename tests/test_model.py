"""The MJCF walker: clean compile, pinned structure, and parameters read from the compiled model."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import mujoco
import numpy as np
import pytest

from friwalk_mj import model as names
from friwalk_mj.model import (
    ModelError,
    home_data,
    load_model,
    physics_step,
    tip_over_angle,
    walker_params_from_model,
)
from friwalk_mj.models import SCENE_XML
from friwalk_mj.walker_spec import GRAVITY, WalkerSpec

CONTROL_PERIOD = 0.01  # [s], docs/method.md section 1


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return load_model()


def test_scene_compiles_and_rests_two_seconds_without_warnings(mujoco_log: list[str]) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        m = load_model(SCENE_XML)
    data = home_data(m)
    start = data.qpos.copy()
    mujoco.mj_step(m, data, nstep=round(2.0 / m.opt.timestep))
    assert mujoco_log == []
    assert not data.warning.number.any()
    # The home keyframe is the settled rest state: nothing should move by more than a micrometre.
    assert np.max(np.abs(data.qpos - start)) < 1e-6
    assert np.max(np.abs(data.qvel)) < 1e-6


def test_load_model_raises_on_compile_errors_and_warnings(tmp_path: Path) -> None:
    broken = tmp_path / "broken.xml"
    broken.write_text('<mujoco><worldbody><geom type="nonsense"/></worldbody></mujoco>')
    with pytest.raises(ModelError, match=r"broken\.xml"):
        load_model(broken)
    deprecated = tmp_path / "deprecated.xml"
    deprecated.write_text(
        '<mujoco><statistic meaninertia="1"/><worldbody><geom size="1 1 0.1" type="plane"/>'
        "</worldbody></mujoco>"
    )
    with pytest.raises(ModelError, match="compiler warnings"):
        load_model(deprecated)


def test_object_counts_are_pinned(model: mujoco.MjModel) -> None:
    """A change here must be deliberate: update the counts, the constants and the README."""
    counts = {
        "nbody": model.nbody,
        "njnt": model.njnt,
        "nq": model.nq,
        "nv": model.nv,
        "nu": model.nu,
        "neq": model.neq,
        "nsensor": model.nsensor,
        "nsite": model.nsite,
        "ngeom": model.ngeom,
        "nkey": model.nkey,
    }
    assert counts == {
        "nbody": 8,
        "njnt": 7,
        "nq": 13,
        "nv": 12,
        "nu": 2,
        "neq": 2,
        "nsensor": 6,
        "nsite": 4,
        "ngeom": 32,
        "nkey": 1,
    }


def test_every_constant_names_an_element_and_every_element_is_named(model: mujoco.MjModel) -> None:
    prefixes = {
        "_BODY": mujoco.mjtObj.mjOBJ_BODY,
        "_JOINT": mujoco.mjtObj.mjOBJ_JOINT,
        "_GEOM": mujoco.mjtObj.mjOBJ_GEOM,
        "_ACTUATOR": mujoco.mjtObj.mjOBJ_ACTUATOR,
        "_EQUALITY": mujoco.mjtObj.mjOBJ_EQUALITY,
        "_SITE": mujoco.mjtObj.mjOBJ_SITE,
        "_SENSOR": mujoco.mjtObj.mjOBJ_SENSOR,
        "_KEYFRAME": mujoco.mjtObj.mjOBJ_KEY,
    }
    # Elements that only a WalkerSpec adds.
    varied = load_model(walker=WalkerSpec(payload_mass=1.0))
    spec_only = {
        "PAYLOAD_BODY",
        "REAR_LOAD_SITE_LEFT",
        "REAR_LOAD_SITE_RIGHT",
        "REAR_LOAD_SENSOR_LEFT",
        "REAR_LOAD_SENSOR_RIGHT",
    }
    checked = 0
    for constant, value in vars(names).items():
        if not constant.isupper() or constant.startswith("_") or not isinstance(value, str):
            continue
        kinds = [kind for suffix, kind in prefixes.items() if suffix in constant]
        assert len(kinds) == 1, f"constant {constant} has no recognised kind"
        found = mujoco.mj_name2id(model, kinds[0], value) >= 0
        assert found != (constant in spec_only), f"{constant} = {value!r}"
        assert mujoco.mj_name2id(varied, kinds[0], value) >= 0, f"{constant} = {value!r} not found"
        checked += 1
    assert checked >= 30
    for count, accessor in (
        (model.njnt, model.joint),
        (model.nu, model.actuator),
        (model.nsite, model.site),
        (model.nsensor, model.sensor),
        (model.neq, model.equality),
        (model.nkey, model.key),
    ):
        for index in range(count):
            assert accessor(index).name, f"unnamed {accessor.__name__} {index}"


def test_physics_options(model: mujoco.MjModel) -> None:
    steps = CONTROL_PERIOD / model.opt.timestep
    assert steps == round(steps) and round(steps) >= 1
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert model.opt.impratio == 10.0
    assert model.key(names.HOME_KEYFRAME).id == 0
    # Both plants integrate at the MJCF's step; the ideal plant's slope force uses GRAVITY.
    assert physics_step() == physics_step(SCENE_XML) == model.opt.timestep == 0.002
    np.testing.assert_array_equal(model.opt.gravity, (0.0, 0.0, -GRAVITY))


def test_walker_params_match_the_paper(model: mujoco.MjModel) -> None:
    p = walker_params_from_model(model)
    assert math.isclose(p.r, 0.10, rel_tol=1e-12)
    assert math.isclose(p.d, 0.50, rel_tol=1e-9)
    assert math.isclose(p.b_w, 0.1, rel_tol=1e-12)
    assert math.isclose(p.b_max, 0.1, rel_tol=1e-12)
    assert math.isclose(p.handle_y, p.d / 2.0, rel_tol=1e-9)
    assert -0.15 <= p.handle_x <= -0.05


def test_walker_params_are_plausible(model: mujoco.MjModel) -> None:
    p = walker_params_from_model(model)
    wheelbase = 0.54  # caster contact ahead of the rear axle [m]
    assert 7.0 <= p.m_body <= 10.0
    assert 0.0 < p.a < wheelbase / 2.0
    # Yaw inertia between a point mass at the CoM and all mass at the frame's far corner.
    assert p.m_body * p.a**2 < p.J_body < p.m_body * (wheelbase**2 + (p.d / 2) ** 2)
    # A solid 0.5 kg disc of radius r: J_w = m r^2 / 2.
    assert math.isclose(p.J_w, 0.5 * 0.5 * p.r**2, rel_tol=1e-9)


def test_tip_over_angle_is_backwards_over_the_rear_axle(model: mujoco.MjModel) -> None:
    """The nearest support edge is the rear axle line (a = 0.157 m behind the CoM)."""
    p = walker_params_from_model(model)
    data = home_data(model)
    com_height = float(data.subtree_com[model.body(names.CHASSIS_BODY).id][2])
    assert tip_over_angle(model) == pytest.approx(math.atan2(p.a, com_height), rel=2e-3)


def test_params_agree_with_the_mass_matrix(model: mujoco.MjModel) -> None:
    """J_body, m_body, m_body a and J_w against MuJoCo's joint-space inertia at home.

    The free joint's dofs are (linear velocity of the body origin, world; angular velocity, body
    frame), and the body origin is the axle mid-point, so M[rot z, rot z] is the yaw inertia about
    the axle mid-point and M[lin y, rot z] = m_body a.
    """
    p = walker_params_from_model(model)
    data = home_data(model)
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)
    root = model.jnt_dofadr[model.joint(names.ROOT_JOINT).id]
    lin_x, lin_y, rot_z = root, root + 1, root + 5
    assert math.isclose(full[rot_z, rot_z], p.J_body, rel_tol=1e-9)
    assert math.isclose(full[lin_x, lin_x], p.m_body, rel_tol=1e-12)
    assert math.isclose(full[lin_y, rot_z], p.m_body * p.a, rel_tol=1e-6)
    for joint in (names.REAR_WHEEL_JOINT_LEFT, names.REAR_WHEEL_JOINT_RIGHT):
        dof = model.jnt_dofadr[model.joint(joint).id]
        assert math.isclose(full[dof, dof], p.J_w, rel_tol=1e-9)


def test_wheel_coordinate_mass_matrix_is_the_projected_mujoco_inertia(
    model: mujoco.MjModel,
) -> None:
    """Spec 2.2: M = G^T M_mujoco G, G the no-slip map from (alpha_l', alpha_r') to qvel.

    G sets v = r (a_l + a_r)/2 along body x, omega = r (a_r - a_l)/d about z and the wheel
    spins, and leaves the caster dofs at zero: the ideal model neglects caster spin and swivel
    (they add about 1 % to m), so those columns are zero here by construction.
    """
    p = walker_params_from_model(model)
    data = home_data(model)
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)
    root = model.jnt_dofadr[model.joint(names.ROOT_JOINT).id]
    rot = data.xmat[model.body(names.CHASSIS_BODY).id].reshape(3, 3)
    g = np.zeros((model.nv, 2))
    for column, sign in ((0, -1.0), (1, 1.0)):
        g[root : root + 3, column] = rot[:, 0] * p.r / 2.0
        g[root + 5, column] = sign * p.r / p.d
    g[model.jnt_dofadr[model.joint(names.REAR_WHEEL_JOINT_LEFT).id], 0] = 1.0
    g[model.jnt_dofadr[model.joint(names.REAR_WHEEL_JOINT_RIGHT).id], 1] = 1.0
    np.testing.assert_allclose(g.T @ full @ g, p.wheel_mass_matrix, rtol=1e-6)


def test_walker_params_rejects_an_asymmetric_walker(tmp_path: Path) -> None:
    walker = (Path(SCENE_XML).parent / "friwalk.xml").read_text()
    lopsided = walker.replace(
        '<body name="rear_wheel_left" pos="0 0.25 0">',
        '<body name="rear_wheel_left" pos="0 0.26 0">',
    )
    assert lopsided != walker
    (tmp_path / "friwalk.xml").write_text(lopsided)
    (tmp_path / "scene.xml").write_text(Path(SCENE_XML).read_text())
    with pytest.raises(ModelError, match="mid-point"):
        walker_params_from_model(load_model(tmp_path / "scene.xml"))
