"""The vectorised forms of the guidance's pieces equal their scalar forms element by element to
the bit, on the values the whole-controller test never sends them (NaN, infinities, signed
zeros, huge values, arguments next to each branch's threshold), refuse what the scalar forms
refuse, and use no numpy transcendental function (whose kernels depend on the CPU)."""

from __future__ import annotations

import ast
import math
import struct
from pathlib import Path as FilePath
from typing import Any

import numpy as np
import pytest

from friwalk_mj import sensors
from friwalk_mj.controllers import allocation, brakes, following, path
from friwalk_mj.controllers.brakes import BrakeModel, FrictionBrake, ViscousBrake, batch_kind
from friwalk_mj.controllers.following import FollowingGains, FollowingInputs
from friwalk_mj.controllers.validation import InvalidParameter
from friwalk_mj.controllers.walker import WalkerParams


@pytest.fixture(autouse=True)
def _quiet_numpy():
    """NaN and infinite arguments make numpy warn (the scalar forms' floats do not); the
    results are what is compared."""
    with np.errstate(all="ignore"):
        yield


SPECIAL = [math.nan, math.inf, -math.inf, 0.0, -0.0, 1e300, -1e300, 5e-324, -5e-324, 1e-12]


def _bits(x: Any) -> bytes:
    return struct.pack("<d", float(x))


def _equal(scalar: Any, batch: Any, i: int) -> None:
    """The i-th element of each batch output is the scalar output's, to the bit."""
    for k, (s, b) in enumerate(zip(scalar, batch, strict=True)):
        got = b[i]
        if isinstance(s, bool) or isinstance(got, np.bool_):
            assert bool(s) == bool(got), (k, s, got)
        else:
            assert _bits(s) == _bits(got), (k, s, float(got))


def _values(rng: np.random.Generator, n: int, scale: float) -> np.ndarray:
    """n floats: specials, values next to zero, and random ones of size ``scale``."""
    random = rng.normal(0.0, scale, n - len(SPECIAL) - 4)
    near = [1e-4, -1e-4, 1e-3 * (1 - 1e-16), -1e-3]
    return rng.permutation(np.array([*SPECIAL, *near, *random]))


def test_the_box_allocation_equals_its_scalar_form_on_special_requests() -> None:
    rng = np.random.default_rng(1)
    n = 400
    l_lo, r_lo = -rng.uniform(0, 2, n), -rng.uniform(0, 2, n)
    l_hi, r_hi = rng.uniform(0, 2, n), rng.uniform(0, 2, n)
    l_lo[:40] = l_hi[:40] = 0.0  # collapsed boxes (a wheel at rest)
    r_lo[20:60] = -0.0
    diff = _values(rng, n, 2.0)
    diff[100:140] = (r_hi - l_lo)[100:140]  # exactly at the ends of N
    diff[140:180] = (r_lo - l_hi)[140:180]
    for gamma in (np.ones(n), np.zeros(n), rng.choice([0.0, 1.0, 0.3], n)):
        batch = allocation.allocate_boxes_batch(l_lo, l_hi, r_lo, r_hi, diff, gamma)
        for i in range(n):
            args = (l_lo[i], l_hi[i], r_lo[i], r_hi[i], diff[i], gamma[i])
            _equal(allocation.allocate_boxes(*(float(a) for a in args)), batch, i)


def test_the_boxes_and_rocb_equal_their_scalar_forms_on_special_speeds() -> None:
    rng = np.random.default_rng(2)
    n = 300
    w = _values(rng, n, 5.0)
    b_max = rng.choice([0.1, 1e300, 0.0], n)
    lo, hi = allocation.viscous_boxes_batch(b_max, w)
    c_lo, c_hi = allocation.capacity_boxes_batch(w, b_max)
    for i in range(n):
        _equal(allocation._viscous_box(float(b_max[i]), float(w[i])), (lo, hi), i)
        _equal(allocation.capacity_box(float(w[i]), float(b_max[i])), (c_lo, c_hi), i)
    l, th = _values(rng, n, 1.0), _values(rng, n, 1.0)
    T_d = rng.choice([1e-300, 0.02, 0.5, 1e300], n)
    f = allocation.rocb_factor_batch(l, th, T_d)
    for i in range(n):
        _equal((allocation.rocb_factor(float(l[i]), float(th[i]), float(T_d[i])),), (f,), i)
    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(InvalidParameter, match="T_d must be finite and > 0"):
            allocation.rocb_factor_batch(l[:3], th[:3], np.array([0.5, bad, 0.5]))


@pytest.mark.parametrize("kind", [ViscousBrake, FrictionBrake])
def test_the_brake_models_vectorised_forms_equal_their_scalar_methods(kind: type) -> None:
    rng = np.random.default_rng(3)
    n = 300
    group: list[BrakeModel] = [
        kind(b_max=float(rng.uniform(0.05, 2.0)))
        if kind is ViscousBrake
        else kind(torque_max=float(rng.uniform(0.1, 5.0)))
        for _ in range(n)
    ]
    w_l, w_r = _values(rng, n, 3.0), _values(rng, n, 3.0)
    w_l[:30] = 1e-5 * rng.normal(size=30)  # below the resolution
    tau_h_l, tau_h_r = _values(rng, n, 2.0), _values(rng, n, 2.0)
    res = rng.choice([0.0, 1e-3, 0.02], n)
    request, gamma = _values(rng, n, 1.0), rng.choice([0.0, 1.0, 0.5], n)
    tau_l, tau_r = _values(rng, n, 1.0), _values(rng, n, 1.0)

    acting = kind.acting_speeds_batch(group, w_l, w_r, tau_h_l, tau_h_r, res)
    allocated = kind.allocate_batch(group, w_l, w_r, request, gamma, res)
    levels = kind.levels_batch(group, tau_l, tau_r, w_l, w_r, res)
    # The torque: every special speed at every resolution (0 takes the sign's other branch).
    speeds = np.array([*SPECIAL, 1e-4, -1e-4, 2e-3, -0.5, 3.0])
    grid_w, grid_res, grid_level = (
        a.ravel() for a in np.meshgrid(speeds, [0.0, 1e-3, 0.02], [0.0, -0.0, 0.4, 1.0])
    )
    grid_group = [group[i % n] for i in range(len(grid_w))]
    torques = kind.torque_batch(grid_group, grid_level, grid_w, grid_res)
    for i, b in enumerate(grid_group):
        scalar = b.torque(float(grid_level[i]), float(grid_w[i]), float(grid_res[i]))
        assert _bits(scalar) == _bits(torques[i]), (grid_level[i], grid_w[i], grid_res[i])
        f = float
        _equal(b.acting_speeds(f(w_l[i]), f(w_r[i]), f(tau_h_l[i]), f(tau_h_r[i]), f(res[i])),
               acting, i)  # fmt: skip
        _equal(b.allocate(f(w_l[i]), f(w_r[i]), f(request[i]), f(gamma[i]), f(res[i])),
               allocated, i)  # fmt: skip
        _equal(b.levels(f(tau_l[i]), f(tau_r[i]), f(w_l[i]), f(w_r[i]), f(res[i])), levels, i)

    for bad in (-1.0, math.inf, math.nan):
        bad_res = np.array([0.01, bad])
        two = group[:2]
        with pytest.raises(InvalidParameter) as scalar_error:
            two[1].levels(0.1, 0.1, 1.0, 1.0, bad)
        with pytest.raises(InvalidParameter) as batch_error:
            kind.levels_batch(two, tau_l[:2], tau_r[:2], w_l[:2], w_r[:2], bad_res)
        assert str(batch_error.value) == str(scalar_error.value)


def test_a_brake_subclass_gets_its_parents_vectorised_forms_only_if_it_defines_them_all() -> None:
    class Halved(FrictionBrake):
        def levels(self, *args: float) -> tuple[float, float]:  # type: ignore[override]
            left, right = super().levels(*args)  # type: ignore[arg-type]
            return 0.5 * left, 0.5 * right

        @classmethod
        def allocate_batch(cls, *args: Any) -> Any:
            return FrictionBrake.allocate_batch.__func__(cls, *args)  # type: ignore[attr-defined]

    assert batch_kind(ViscousBrake()) is ViscousBrake
    assert batch_kind(FrictionBrake()) is FrictionBrake
    assert batch_kind(Halved()) is BrakeModel  # brake by brake: its own scalar levels
    group = [Halved(torque_max=1.0)] * 2
    ones, res = np.ones(2), np.full(2, 1e-3)
    levels = batch_kind(group[0]).levels_batch(group, -ones, -ones, ones, ones, res)
    assert levels[0].tolist() == [0.5, 0.5]


def _walker() -> WalkerParams:
    return WalkerParams(r=0.1, d=0.5, b_w=0.1, b_max=0.1, m_body=8.0, J_body=0.9, J_w=0.005, a=0.15)


def test_the_frenet_errors_and_the_law_equal_their_scalar_forms_on_special_states() -> None:
    rng = np.random.default_rng(4)
    paths = [
        path.Path.from_waypoints([(0.0, 0.0), (6.0, 0.0)], 0.5),
        path.Path.from_pieces((1.0, -2.0), 0.3, [(4.0, 0.8)]),
        path.Path.from_waypoints([(0.0, 0.0), (2.0, 1.5), (4.0, -1.0)], 0.4),
    ]
    n = 240
    chosen = [paths[int(k)] for k in rng.integers(len(paths), size=n)]
    s = rng.uniform(-1.0, 8.0, n)
    x, y = rng.normal(2.0, 3.0, n), rng.normal(0.0, 3.0, n)
    theta = _values(rng, n, 3.0)
    theta[::7] = 1e-7 * rng.normal(size=len(theta[::7]))  # heading errors near the sinc series
    v, omega, v_dot = _values(rng, n, 0.8), _values(rng, n, 0.5), _values(rng, n, 0.3)
    gains = FollowingGains()
    walker = _walker()
    frenet = path.frenet_batch(chosen, x, y, theta, s)
    table = np.array(gains.as_tuple(), dtype=float)[:, None] * np.ones(n)
    law = following.follow_batch(
        chosen, s, x, y, theta, v, omega, v_dot, table, np.full(n, walker.a_f),
        np.full(n, walker.a_n),
    )  # fmt: skip
    for i, p in enumerate(chosen):
        f = float
        errors = p.frenet(f(x[i]), f(y[i]), f(theta[i]), f(s[i]))
        _equal((*errors, p.curvature(f(s[i]))), frenet, i)
        inputs = FollowingInputs(f(x[i]), f(y[i]), f(theta[i]), f(v[i]), f(omega[i]), f(v_dot[i]))
        _equal(following.follow(p, f(s[i]), inputs, gains, walker), law, i)


def test_the_sinc_series_branches_equal_their_scalar_forms() -> None:
    near = np.geomspace(1e-6, 3e-3, 300)  # both sides of the series' thresholds
    x = np.array([0.0, -0.0, 1e-8, -1e-8, 1e-4, 1e-3, 0.5, math.nan, math.inf, *near, *-near])
    sinc, prime = following._sinc_batch(x), following._sinc_prime_batch(x)
    with np.errstate(all="ignore"):
        for i, e in enumerate(x.tolist()):
            if math.isinf(e):
                continue  # the scalar forms' sin(inf) raises; the law never gets there
            _equal((following._sinc(e), following._sinc_prime(e)), (sinc, prime), i)


_BANNED = {
    "sin", "cos", "tan", "tanh", "sinh", "cosh", "exp", "expm1", "exp2", "log", "log1p",
    "log2", "log10", "arctan", "arctan2", "arcsin", "arccos", "hypot", "power",
    "float_power", "cbrt",
}  # fmt: skip


def test_the_vectorised_forms_use_no_numpy_transcendental_function_and_no_power() -> None:
    """numpy picks its transcendental kernels for the CPU at run time, so a vectorised form
    that used one could equal its scalar form on this machine and not on another: every
    ``*_batch`` function (and the shared law), in the controllers and in the simulation (the
    person, the sensors), takes them from controllers/exact.py."""
    roots = (FilePath(brakes.__file__).parent, FilePath(sensors.__file__).parent)
    offences = []
    for source in sorted(p for root in roots for p in root.rglob("*.py")):
        if source.name == "exact.py":
            continue
        tree = ast.parse(source.read_text())
        for fn in ast.walk(tree):
            if not isinstance(fn, ast.FunctionDef):
                continue
            if not (
                fn.name.endswith("_batch")
                or fn.name in {"_law", "_guidance_batch", "_rates", "_moving"}
            ):
                continue
            for node in ast.walk(fn):
                if (
                    isinstance(node, ast.Attribute)
                    and isinstance(node.value, ast.Name)
                    and node.value.id in {"np", "numpy"}
                    and node.attr in _BANNED
                ):
                    offences.append(f"{source.name}:{node.lineno} {fn.name}: np.{node.attr}")
                if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow):
                    offences.append(f"{source.name}:{node.lineno} {fn.name}: **")
    assert not offences, offences
