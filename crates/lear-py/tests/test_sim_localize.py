"""The synthetic world and the localiser: `lear.simulate` and `lear.localize` write what
`lear simulate` and `lear localize` write; `Localizer` refines frames held in memory."""

import json
from pathlib import Path

import numpy as np
import pytest

import lear
from conftest import make_events, run

SIZE = (128, 128)  # the smallest network input, for the 128x128 event frames of a 256x256 sensor


@pytest.fixture(scope="session")
def sequence(tmp_path_factory):
    out = tmp_path_factory.mktemp("seq")
    info = lear.simulate(out, preset="indoor", seconds=0.7, width=256, height=256, seed=3)
    return out, info


def test_simulate_writes_a_complete_sequence(sequence):
    out, info = sequence
    assert info["name"] == "sim_indoor_3"
    for key in ("data", "pose_gt", "global_map", "preview"):
        assert Path(info[key]).is_file(), key
    assert not [p for p in out.iterdir() if ".part" in p.name]
    assert info["events"] > 1000 and info["poses"] == 8 and info["map_points"] > 100
    events = lear.read_events(info["data"], camera="left")
    assert len(events["t"]) == info["events"]
    assert np.all(np.diff(events["t"]) >= 0)


def test_simulate_errors():
    with pytest.raises(ValueError, match="presets: indoor"):
        lear.simulate("/tmp/never-written", preset="moon")


def test_simulate_equals_the_lear_binary(tmp_path, lear_bin):
    h5py = pytest.importorskip("h5py")
    args = dict(preset="corridor", seconds=0.3, width=64, height=48, seed=2)
    py = lear.simulate(tmp_path / "py", **args)
    run([lear_bin, "simulate", "--preset", "corridor", "--seconds", 0.3, "--width", 64, "--height", 48, "--seed", 2, "--out", tmp_path / "cli"])
    name = py["name"]
    cli_data = tmp_path / "cli" / f"{name}_data.h5"
    a, b = lear.read_events(py["data"]), lear.read_events(cli_data)
    for k in "txyp":
        np.testing.assert_array_equal(a[k], b[k])
    with h5py.File(py["pose_gt"]) as fa, h5py.File(tmp_path / "cli" / f"{name}_pose_gt.h5") as fb:
        for key in ("ts", "Cn_T_C0"):
            np.testing.assert_array_equal(fa[key][()], fb[key][()])
    assert Path(py["global_map"]).read_bytes() == (tmp_path / "cli" / f"{name}_global.pcd").read_bytes()
    assert (tmp_path / "py" / "resolved.toml").read_text() == (tmp_path / "cli" / "resolved.toml").read_text()


def test_localize_writes_the_commands_files(sequence, tmp_path):
    seq, _ = sequence
    out = tmp_path / "loc"
    summary = lear.localize(seq, out, init_pose=(2, 0.1, -0.05, 0.02, 0.01, -0.02, 0.03), size=SIZE, iters=2)
    assert summary["frames"] == 1 and summary["arch"] == "lear"
    for name in ("refined.tum", "initial.tum", "errors.csv", "summary.json", "trajectory.png"):
        assert (out / name).is_file(), name
    assert json.loads((out / "summary.json").read_text())["frames"] == 1


def test_localize_equals_the_lear_binary(sequence, tmp_path, lear_bin):
    seq, _ = sequence
    csv = tmp_path / "init.csv"
    csv.write_text("id,tx,ty,tz,rx,ry,rz\n2,0.1,-0.05,0.02,0.01,-0.02,0.03\n4,-0.2,0.1,0.0,0.0,0.03,0.0\n")
    py = tmp_path / "py"
    lear.localize(seq, py, init_poses=csv, size=SIZE, iters=2, flow2pose="subpixel")
    cli = tmp_path / "cli"
    run([lear_bin, "localize", "--sequence", seq, "--init-poses", csv, "--size", "128x128", "--iters", 2, "--flow2pose", "subpixel", "--out", cli])
    for name in ("refined.tum", "initial.tum"):
        assert (py / name).read_text() == (cli / name).read_text(), name


def test_localize_arguments_are_checked(sequence, tmp_path):
    seq, _ = sequence
    with pytest.raises(ValueError, match="no initial poses"):
        lear.localize(seq, tmp_path)
    with pytest.raises(ValueError, match="init_pose has 3 values"):
        lear.localize(seq, tmp_path, init_pose=(1, 2, 3))
    with pytest.raises(lear.LearError, match="missing"):
        lear.localize(tmp_path / "missing", tmp_path, track=True)
    with pytest.raises(ValueError, match="exclude each other"):
        lear.localize(seq, tmp_path, track=True, init_poses=tmp_path / "x.csv")
    with pytest.raises(ValueError, match="probe_deg"):
        lear.localize(seq, tmp_path, track=True, probe_deg=0.0)


@pytest.fixture(scope="session")
def localizer():
    return lear.Localizer("default")


def frame_inputs():
    # A 256x256 sensor (frames 128x128 at half resolution), a wall 6 m ahead.
    camera = {"model": "PINHOLE", "width": 256, "height": 256, "params": [200.0, 200.0, 128.0, 128.0]}
    rng = np.random.default_rng(0)
    wall = np.stack([rng.uniform(-4, 4, 6000), rng.uniform(-3, 3, 6000), np.full(6000, 6.0)], 1).astype(np.float32)
    events = make_events(8000, 256, 256, seed=7, span_us=100_000, hot=256)
    return events, wall, camera


def test_localizer_refines_a_frame_in_memory(localizer):
    assert localizer.arch == "lear" and localizer.card["crop_width"] > 0
    events, wall, camera = frame_inputs()
    init = np.eye(4)
    a = localizer.refine(events, wall, camera, init, size=SIZE, iters=2)
    b = localizer.refine(events, wall, camera, init, size=SIZE, iters=2)
    assert a["failure"] is None and a["cam_from_world"].shape == (4, 4)
    r = a["cam_from_world"][:3, :3]
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-9)
    np.testing.assert_array_equal(a["cam_from_world"], b["cam_from_world"])
    assert a["correction_cm"] > 0 and a["matches"] > 100
    assert a["matches"] == b["matches"] and a["inliers"] == b["inliers"]
    # The correction is the pose's change: refining from a moved start moves the result.
    moved = np.eye(4)
    moved[0, 3] = 0.3
    c = localizer.refine(events, wall, camera, moved, size=SIZE, iters=2)
    assert not np.array_equal(c["cam_from_world"], a["cam_from_world"])


def test_localizer_reports_failures(localizer):
    events, _, camera = frame_inputs()
    empty = np.zeros((0, 3), np.float32)
    out = localizer.refine(events, empty, camera, np.eye(4), size=SIZE, iters=2)
    assert out["cam_from_world"] is None and out["failure"]
    none = {k: v[:0] for k, v in events.items()}
    with pytest.raises(ValueError, match="STC and Trail"):
        localizer.refine(none, empty, camera, np.eye(4), size=SIZE)
    with pytest.raises(ValueError, match="not a rotation"):
        localizer.refine(events, empty, camera, np.diag([1.0, 1.0, 2.0, 1.0]), size=SIZE)
    with pytest.raises(lear.LearError, match="multiples of 8"):
        localizer.refine(events, empty, camera, np.eye(4), size=(120, 128))


@pytest.fixture(scope="session")
def rgb_model(tmp_path_factory, lear_bin):
    """A sequence with a standard camera and a one-step I2D-Loc model exported from it (the
    commands, not a model that localises)."""
    root = tmp_path_factory.mktemp("rgb")
    seq = root / "raw" / "sim_indoor_3"
    lear.simulate(seq, preset="indoor", seconds=1.6, width=192, height=144, seed=3, standard_camera_hz=10)
    run([lear_bin, "prepare", "m3ed", root / "raw", "--camera", "rgb", "--out", root / "prep", "--threads", 1])
    run([lear_bin, "train", "--arch", "i2dloc", "--net", "tiny", "--data", root / "prep", "--size", "64x48", "--steps", 1, "--out", root / "run"])
    run([lear_bin, "export", "--checkpoint", root / "run", "--out", root / "model"])
    return seq, root / "model"


def test_localize_on_the_rgb_camera_equals_the_lear_binary(rgb_model, tmp_path, lear_bin):
    seq, model = rgb_model
    init = (3, 0.05, -0.02, 0.01, 0.01, 0.0, -0.01)
    # The model's input is the default camera; naming it changes nothing.
    a = lear.localize(seq, tmp_path / "default", model=str(model), init_pose=init, iters=2)
    b = lear.localize(seq, tmp_path / "named", model=str(model), camera="rgb", init_pose=init, iters=2)
    assert a["frames"] == b["frames"] == 1 and a["arch"] == "i2dloc"
    assert (tmp_path / "default" / "refined.tum").read_text() == (tmp_path / "named" / "refined.tum").read_text()
    cli = tmp_path / "cli"
    run([lear_bin, "localize", "--model", model, "--sequence", seq, "--init-pose", ",".join(map(str, init)), "--iters", 2, "--out", cli])
    assert (tmp_path / "default" / "refined.tum").read_text() == (cli / "refined.tum").read_text()


def test_localize_refuses_a_camera_the_model_does_not_read(rgb_model, sequence, tmp_path):
    seq, model = rgb_model
    with pytest.raises(lear.LearError, match="model.bpk|model.toml"):
        lear.localize(seq, tmp_path / "left", model=str(model), camera="left", init_pose=(3, 0, 0, 0, 0, 0, 0), iters=2)
    events_seq, _ = sequence
    with pytest.raises(lear.LearError, match="model.bpk|model.toml"):
        lear.localize(events_seq, tmp_path / "rgb", camera="rgb", init_pose=(2, 0, 0, 0, 0, 0, 0), size=SIZE, iters=2)
