"""Recordings: written from synthetic blocks, checked with ``rerun rrd verify`` and read back."""

from __future__ import annotations

import math
import subprocess
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
import pyarrow as pa
import pytest
from rerun.chunk import RrdReader
from rerun.error_utils import RerunWarning

from friwalk_mj.recording import REQUIRED_KEYS, Recorder, RecordingError, read_recording

RERUN = Path(sys.executable).with_name("rerun")
DT = 0.01  # [s] control period of the synthetic runs

# A floor, a chassis box with two handle sites, a wheel cylinder turned to the y axis, a caster
# body with a sphere and a capsule stem, a mesh, and a collision-only geom (group 3) not to draw.
# The chassis starts yawed: geometry must still come out in its own frame.
TINY_WALKER = """
<mujoco>
  <compiler angle="radian"/>
  <asset>
    <mesh name="tetra" vertex="0 0 0  0.1 0 0  0 0.1 0  0 0 0.1"/>
  </asset>
  <worldbody>
    <geom name="floor" type="plane" size="5 5 0.1"/>
    <body name="chassis" pos="0 0 0.3" euler="0 0 0.7">
      <freejoint/>
      <geom name="frame" type="box" size="0.3 0.25 0.02"/>
      <geom name="basket" type="mesh" mesh="tetra" pos="0.1 0 0.1"/>
      <geom name="hidden" type="box" size="0.1 0.1 0.1" group="3"/>
      <site name="handle_left" pos="-0.2 0.26 0.6"/>
      <site name="handle_right" pos="-0.2 -0.26 0.6"/>
      <body name="wheel_left" pos="-0.3 0.28 -0.2">
        <joint type="hinge" axis="0 1 0"/>
        <geom name="wheel_left" type="cylinder" size="0.1 0.02" euler="1.5707963 0 0"/>
      </body>
      <body name="caster" pos="0.3 0 -0.25">
        <geom name="caster" type="sphere" size="0.05"/>
        <geom name="stem" type="capsule" size="0.01 0.05" pos="0 0 0.1"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(TINY_WALKER)


def synthetic_series(n: int, *, guided: bool = True) -> dict[str, np.ndarray]:
    """``n`` ticks of a walker driving along x with gently varying columns."""
    t = DT * np.arange(n)
    series = {key: np.sin(0.7 * t + i) for i, key in enumerate(REQUIRED_KEYS)}
    series.update(
        t=t,
        x=0.8 * t,
        y=0.1 * np.sin(t),
        theta=0.1 * np.cos(t),
        level_left=0.5 + 0.5 * np.sin(t),
        level_right=0.5 - 0.5 * np.sin(t),
        ctrl_target_s=0.8 * t + 0.2,
        ctrl_f=np.sin(t) ** 2,
        ctrl_infeasible=(np.sin(3 * t) > 0.9).astype(float),
    )
    if not guided:  # a controller whose diagnostics are NaN (the paper's, on implausible input)
        for key in ("ctrl_target_s", "ctrl_f"):
            series[key] = np.full(n, math.nan)
        series["ctrl_infeasible"] = np.zeros(n)
    return series


def blocks(series: dict[str, np.ndarray], size: int) -> list[dict[str, np.ndarray]]:
    n = len(series["t"])
    return [{k: v[a : a + size] for k, v in series.items()} for a in range(0, n, size)]


PATH_XY = np.column_stack((np.linspace(0.0, 30.0, 61), np.zeros(61)))


def recorder(out: Path, **kwargs) -> Recorder:
    return Recorder(out, recording_id="test", path_xy=PATH_XY, T_d=0.5, **kwargs)


def verify(path: Path, *, footers: bool = True) -> subprocess.CompletedProcess[str]:
    args = [str(RERUN), "rrd", "verify", str(path)]
    if not footers:
        args += ["--check-footers", "false"]
    return subprocess.run(args, capture_output=True, text=True, timeout=60, check=False)


def temporal(path: Path, entity: str) -> list[pa.RecordBatch]:
    chunks = RrdReader(path).stream().to_chunks()
    return [c.to_record_batch() for c in chunks if c.entity_path == entity and not c.is_static]


def static(path: Path, entity: str) -> pa.RecordBatch:
    chunks = RrdReader(path).stream().to_chunks()
    found = [c.to_record_batch() for c in chunks if c.entity_path == entity and c.is_static]
    assert len(found) == 1, f"{entity}: {len(found)} static chunks"
    return found[0]


def scalar_series(path: Path, entity: str) -> tuple[np.ndarray, np.ndarray]:
    """Times [s] and values of a scalar entity, in time order."""
    batches = temporal(path, entity)
    assert batches, f"no temporal data at {entity}"
    t = np.concatenate([b.column("sim_time").cast(pa.int64()).to_numpy() for b in batches])
    v = np.concatenate([b.column("Scalars:scalars").flatten().to_numpy() for b in batches])
    order = np.argsort(t, kind="stable")
    return 1e-9 * t[order], v[order]


def test_recording_verifies_reads_back_and_is_cheap(tmp_path: Path, model: mujoco.MjModel) -> None:
    out = tmp_path / "run.rrd"
    n = 2500  # a 25 s run
    series = synthetic_series(n)
    rec = recorder(out, model=model)
    elapsed = 0.0
    for block in blocks(series, 250):
        start = time.perf_counter()
        rec.log_block(block)
        elapsed += time.perf_counter() - start
    rec.close()
    print(f"log_block for {n} ticks: {1e3 * elapsed:.1f} ms")
    assert elapsed < 2.0, f"recording {n} ticks took {elapsed:.2f} s"

    result = verify(out)
    assert result.returncode == 0, result.stdout + result.stderr

    t, level = scalar_series(out, "/brakes/left")
    assert len(t) == n
    np.testing.assert_allclose(t, series["t"], atol=1e-9)
    np.testing.assert_array_equal(level, series["level_left"])
    _, t_d = scalar_series(out, "/comfort/T_d")
    np.testing.assert_array_equal(t_d, np.full(n, 0.5))

    # Poses decimated to ~30 Hz (plus each block's last tick), not one per tick.
    pose_batches = temporal(out, "/world/walker")
    poses = sum(b.num_rows for b in pose_batches)
    assert 25 * 30 <= poses <= 25 * 30 + 10 + 1
    first = min(pose_batches, key=lambda b: b.column("sim_time")[0].value)
    translation = first.column("Transform3D:translation")[0].values.flatten().to_numpy()
    np.testing.assert_allclose(translation, [0.0, 0.0, 0.3], atol=1e-6)  # z: chassis height
    quaternion = first.column("Transform3D:quaternion")[0].values.flatten().to_numpy()
    np.testing.assert_allclose(quaternion, [0.0, 0.0, math.sin(0.05), math.cos(0.05)], atol=1e-6)

    # Geometry: the visible geoms of the chassis and its descendants, in the chassis frame.
    entities = {c.entity_path for c in RrdReader(out).stream().to_chunks()}
    geoms = {e for e in entities if e.startswith("/world/walker/geometry/")}
    expected = ("frame", "basket", "wheel_left", "caster", "stem")
    assert geoms == {f"/world/walker/geometry/{g}" for g in expected}
    wheel = static(out, "/world/walker/geometry/wheel_left")
    centre = wheel.column("Cylinders3D:centers").flatten().flatten().to_numpy()
    np.testing.assert_allclose(centre, [-0.3, 0.28, -0.2], atol=1e-9)
    quat = wheel.column("Cylinders3D:quaternions").flatten().flatten().to_numpy()
    half = math.sqrt(0.5)  # 90 degrees about x, as (x, y, z, w)
    np.testing.assert_allclose(np.abs(quat), [half, 0.0, 0.0, half], atol=1e-6)
    stem = static(out, "/world/walker/geometry/stem")
    start = stem.column("Capsules3D:translations").flatten().flatten().to_numpy()
    np.testing.assert_allclose(start, [0.3, 0.0, -0.2], atol=1e-9)  # Rerun's capsules start there
    np.testing.assert_allclose(stem.column("Capsules3D:lengths").flatten().to_numpy(), [0.1])
    handles = static(out, "/world/walker/handles").column("Arrows3D:origins")
    origins = handles.flatten().flatten().to_numpy().reshape(-1, 3)
    np.testing.assert_allclose(origins, [[-0.2, 0.26, 0.6], [-0.2, -0.26, 0.6]], atol=1e-9)


def test_partial_run_is_readable(tmp_path: Path, model: mujoco.MjModel) -> None:
    out = tmp_path / "partial.rrd"
    first, second, *_ = blocks(synthetic_series(1000), 300)
    rec = recorder(out, model=model, chunk_ticks=300)
    rec.log_block(first)

    # Still open, as after a crash: a full chunk sent and flushed, no footer yet.
    result = verify(out, footers=False)
    assert result.returncode == 0, result.stdout + result.stderr
    with pytest.warns(RerunWarning, match="no footer"):
        t, _ = scalar_series(out, "/brakes/left")
    assert len(t) == 300

    rec.log_block({k: v[:100] for k, v in second.items()})  # gathered, not yet sent
    with pytest.warns(RerunWarning, match="no footer"):
        assert len(scalar_series(out, "/brakes/left")[0]) == 300
    rec.close()  # sends what is gathered
    rec.close()  # idempotent
    result = verify(out)
    assert result.returncode == 0, result.stdout + result.stderr
    t, level = scalar_series(out, "/brakes/left")
    assert len(t) == 400
    np.testing.assert_array_equal(level[:300], first["level_left"])
    with pytest.raises(RuntimeError, match="closed"):
        rec.log_block(first)


def test_a_recording_cut_inside_a_block_is_read_up_to_the_block_before(
    tmp_path: Path, model: mujoco.MjModel
) -> None:
    """A run killed while a block was written leaves a file cut inside a message: it reads
    back up to the message before (Rerun alone refused the whole file)."""
    out = tmp_path / "run.rrd"
    series = synthetic_series(1000)
    rec = recorder(out, model=model, chunk_ticks=200)
    for block in blocks(series, 200):
        rec.log_block(block)
    rec.close()
    whole = read_recording(out)
    data = out.read_bytes()
    cut = tmp_path / "cut.rrd"
    cut.write_bytes(data[: len(data) // 2 + 7])
    with pytest.raises(RuntimeError, match="exceeds file size"), pytest.warns(RerunWarning):
        RrdReader(cut).stream()
    part = read_recording(cut)
    n = len(part["t"])
    assert 0 < n < len(whole["t"])
    for column, values in part.items():
        np.testing.assert_array_equal(values, whole[column][: len(values)], err_msg=column)
    (tmp_path / "not.rrd").write_text("not a recording")
    with pytest.raises(RecordingError, match=r"not\.rrd cannot be read as a recording"):
        read_recording(tmp_path / "not.rrd")
    with pytest.raises(RecordingError, match="no such recording file"):
        read_recording(tmp_path / "missing.rrd")


def test_nan_diagnostics_and_poses_do_not_crash(tmp_path: Path, model: mujoco.MjModel) -> None:
    out = tmp_path / "unguided.rrd"
    series = synthetic_series(400, guided=False)
    series["x"][100:110] = math.nan  # a diverging plant: those poses are left out
    with recorder(out, model=model) as rec:
        for block in blocks(series, 150):
            rec.log_block(block)
    assert verify(out).returncode == 0
    _, f = scalar_series(out, "/controller/f")
    assert len(f) == 400
    assert np.all(np.isnan(f))
    assert not temporal(out, "/world/target")


def test_handles_come_from_the_model(tmp_path: Path) -> None:
    """No made-up handle height: a model without the handle sites is refused, naming them."""
    no_handles = TINY_WALKER.replace('<site name="handle_left"', '<site name="grip_left"')
    with pytest.raises(ValueError, match="handle_left"):
        recorder(tmp_path / "x.rrd", model=mujoco.MjModel.from_xml_string(no_handles))


def test_estimates_share_the_truth_plot(tmp_path: Path, model: mujoco.MjModel) -> None:
    out = tmp_path / "est.rrd"
    series = synthetic_series(200)
    series["est_wheel_speed_left"] = series["wheel_speed_left"] + 0.01
    series["est_v"] = np.ones(200)  # no truth plot: goes under estimates/
    with recorder(out, model=model, estimate_keys=["est_wheel_speed_left"]) as rec:
        for block in blocks(series, 64):
            rec.log_block(block)
    _, est = scalar_series(out, "/wheels/est_speed_left")
    np.testing.assert_array_equal(est, series["est_wheel_speed_left"])
    _, est_v = scalar_series(out, "/estimates/v")
    assert len(est_v) == 200


def test_bad_input_is_refused(tmp_path: Path, model: mujoco.MjModel) -> None:
    with pytest.raises(ValueError, match="chassis"):
        recorder(tmp_path / "a.rrd", model=model, walker_body="frame")
    with pytest.raises(ValueError, match="nothing to record"):
        recorder(None, model=model)
    with recorder(tmp_path / "b.rrd", model=model) as rec:
        series = synthetic_series(100)
        with pytest.raises(KeyError, match="force_left"):
            rec.log_block({k: v for k, v in series.items() if k != "force_left"})
        with pytest.raises(ValueError, match="shape"):
            rec.log_block({**series, "V": series["V"][:-1]})
        rec.log_block(series)
        with pytest.raises(ValueError, match="backwards"):
            rec.log_block(series)


def test_the_tunnel_is_drawn_beside_the_path(tmp_path: Path, model: mujoco.MjModel) -> None:
    """Its edges lie sqrt(2 T_d) either side of the path, where V = T_d at zero heading error."""
    from friwalk_mj.recording import tunnel_edges

    out = tmp_path / "tunnel.rrd"
    with recorder(out, model=model) as rec:
        rec.log_block(next(iter(blocks(synthetic_series(50), 50))))
    batch = static(out, "/world/tunnel")
    assert batch.num_rows == 1
    left, right = tunnel_edges(PATH_XY, 0.5)
    half = math.sqrt(2 * 0.5)
    for edge, sign in ((left, 1.0), (right, -1.0)):
        # The test path runs along +x first: its left edge is at +y.
        assert edge[0, 1] - PATH_XY[0, 1] == pytest.approx(sign * half)
        gaps = np.min(np.hypot(*(edge[:, None, :2] - PATH_XY[None]).transpose(2, 0, 1)), axis=1)
        assert np.all(gaps <= half + 1e-9) and np.median(gaps) == pytest.approx(half, rel=1e-3)
    # On a counter-clockwise circle of 3 m the left edge runs inside at 2 m, the right at 4 m.
    a = np.linspace(0.0, np.pi, 200)
    circle = np.column_stack((3 * np.cos(a), 3 * np.sin(a)))
    inner, outer = tunnel_edges(circle, 0.5)
    np.testing.assert_allclose(np.hypot(inner[:, 0], inner[:, 1]), 2.0, rtol=1e-3)
    np.testing.assert_allclose(np.hypot(outer[:, 0], outer[:, 1]), 4.0, rtol=1e-3)


def test_the_wheels_turn_and_the_casters_swivel_in_the_3d_view(tmp_path: Path) -> None:
    from friwalk_mj import scenarios
    from friwalk_mj.assembly import simulate
    from friwalk_mj.geometry import walker_geometry
    from friwalk_mj.model import reference_model

    scenario = scenarios.with_overrides(scenarios.get("paper-cooperative"), ["duration=2"])
    run = simulate(scenario).series
    # A walker turning onto its path: the wheels roll, the casters swing out of line.
    assert np.ptp(run["wheel_angle_left"]) > 1.0 and np.ptp(run["caster_swivel_left"]) > 0.05
    ideal = simulate(scenarios.with_overrides(scenario, ["plant=unicycle"])).series
    assert np.ptp(ideal["wheel_angle_right"]) > 1.0 and not np.any(ideal["caster_swivel_left"])
    out = tmp_path / "run.rrd"
    model = reference_model()
    rec = Recorder(out, recording_id="t", path_xy=PATH_XY, T_d=0.5, model=model)
    rec.log_block(run)
    rec.close()
    parts = {part.name: part for part in walker_geometry(model).parts}
    assert set(parts) == {"rear_wheel_left", "rear_wheel_right", "caster_fork_left",
                          "caster_fork_right"}  # fmt: skip
    chunks = RrdReader(out).stream().to_chunks()
    paths = {c.entity_path for c in chunks}
    # Each part's geoms hang under it (the caster wheel under its fork), in its frame.
    assert any(p.startswith("/world/walker/rear_wheel_left/geometry/") for p in paths)
    assert any(p.startswith("/world/walker/caster_fork_right/geometry/") for p in paths)
    for name, column in (("rear_wheel_left", "wheel_angle_left"),
                         ("caster_fork_right", "caster_swivel_right")):  # fmt: skip
        (batch,) = temporal(out, f"/world/walker/{name}")
        t = 1e-9 * batch.column("sim_time").cast(pa.int64()).to_numpy()
        q = np.array(batch.column("Transform3D:quaternion").flatten().to_pylist(), float)
        q = q.reshape(-1, 4)
        part = parts[name]
        # q = q0 * q(axis, angle): undo q0, read the angle about the axis back.
        x0, y0, z0, w0 = part.quaternion
        inv = np.array([-x0, -y0, -z0, w0])
        rel = np.array([_mul(inv, row) for row in q])
        angle = 2 * np.arctan2(rel[:, :3] @ part.axis, rel[:, 3])
        expected = np.interp(t, run["t"], run[column])
        np.testing.assert_allclose(np.unwrap(angle), np.unwrap(expected), atol=1e-6)


def _mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Quaternion product a b, both (x, y, z, w)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ])  # fmt: skip


def test_no_legend_of_a_run_lists_more_series_than_fit_and_every_series_has_a_plot(
    tmp_path: Path,
) -> None:
    from rrd_blueprint import blueprint_views, scalar_entities

    import friwalk_mj
    from friwalk_mj import scenarios
    from friwalk_mj.recording import MAX_LEGEND_SERIES

    scenario = scenarios.with_overrides(
        scenarios.get("paper-cooperative"), ["duration=0.5", "plant=unicycle"]
    )
    friwalk_mj.run(scenario, tmp_path / "run")
    rrd = tmp_path / "run" / "recording.rrd"
    views = blueprint_views(rrd)
    assert max(len(paths) for paths in views.values()) <= MAX_LEGEND_SERIES == 3
    plotted = scalar_entities(rrd, scalars_only=True)
    shown = {path for paths in views.values() for path in paths}
    # The controller's nine diagnostics and the estimates without a truth get plots too.
    assert "/controller/V_target" in plotted and "/estimates/slope" in plotted
    assert plotted <= shown, sorted(plotted - shown)
