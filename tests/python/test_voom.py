"""The Python module voom: a run through Python gives `voom run`'s files byte for byte, the
evaluation gives `voom eval`'s numbers, maps load back as the same arrays, and bad input
raises voom's errors with voom's messages."""
import os
import re
import signal
import threading
from pathlib import Path

import numpy as np
import pytest

import voom
from conftest import voom_eval_json

RUN_FILES = ["trajectory.txt", "keyframes.txt", "map.voom", "objects.json"]
ATE_KEYS = ["pairs", "rmse", "mean", "median", "std", "min", "max", "scale"]
RPE_KEYS = ["pairs", "delta", "trans_rmse", "trans_mean", "trans_median", "trans_std", "trans_min", "trans_max",
            "rot_rmse_deg", "rot_mean_deg", "rot_median_deg", "rot_std_deg", "rot_min_deg", "rot_max_deg"]


def assert_same_files(cli, api, label):
    for name in RUN_FILES:
        a, b = (Path(cli) / name).read_bytes(), (Path(api) / name).read_bytes()
        assert a, f"{cli}/{name} is empty"
        assert a == b, f"{label}: {name} differs from voom run's ({len(a)} against {len(b)} bytes)"


def assert_close(a, b, what, tol=1e-12):
    assert abs(a - b) <= tol, f"{what}: {a!r} against voom eval's {b!r}"


def assert_ate_equal(py, cli, label):
    for key in ATE_KEYS:
        assert_close(py[key], cli[key], f"{label} ate.{key}")
    for key in ["rotation", "translation"]:
        for i, (a, b) in enumerate(zip(py[key], cli[key])):
            assert_close(a, b, f"{label} ate.{key}[{i}]")


def test_import_from_the_build_tree():
    assert voom.__version__
    assert Path(voom.__file__).name == "__init__.py"
    assert {"System", "load_map", "ate", "Error"} <= set(voom.__all__)
    assert issubclass(voom.InputError, voom.Error) and issubclass(voom.InputError, ValueError)
    assert issubclass(voom.OutputError, OSError) and issubclass(voom.Error, RuntimeError)


# ---------------------------------------------------------------------------------------
# A run through Python, the way `voom run --sequential` makes it.

@pytest.fixture(scope="session")
def python_run(synthetic, tmp_path_factory):
    """run_sequence() on the synthetic sequence in a background thread, while this thread keeps
    running Python: the GIL is released. Default mapping mode (lockstep: prefetch and mapping
    threads), which gives --sequential's results."""
    seq = synthetic["seq"]
    slam = voom.System(seq / "camera.yaml")
    result, ticks, progress = {}, [0], []

    def work():
        try:
            result["tracked"] = slam.run_sequence(seq, progress=lambda done, total: progress.append((done, total)))
            slam.shutdown()
        except BaseException as e:  # noqa: B902 - reported below
            result["error"] = e

    thread = threading.Thread(target=work)
    thread.start()
    while thread.is_alive():
        ticks[0] += 1
        thread.join(0.001)
    assert "error" not in result, result.get("error")
    out = tmp_path_factory.mktemp("python_run")
    slam.save_outputs(out)
    return {"slam": slam, "out": out, "tracked": result["tracked"], "ticks": ticks[0], "progress": progress}


def test_run_sequence_gives_the_cli_files_byte_for_byte(synthetic, python_run):
    assert python_run["tracked"] == 60
    assert_same_files(synthetic["cli"], python_run["out"], "run_sequence")
    stats, cli = python_run["slam"].stats(), synthetic["stats"]
    for key in ["frames", "tracked_frames", "lost_frames", "relocalised", "descriptor_recoveries", "keyframes",
                "map_points", "objects"]:
        assert stats[key] == cli[key], key
    for key in ["matches", "drift_frames", "snaps", "snaps_refused"]:
        assert stats["guided"][key] == cli["guided"][key], key
    assert stats["local_ba"] == cli["local_ba"]
    assert stats["local_ba"]["windows"] > 0
    assert python_run["progress"] == [(i, 60) for i in range(1, 61)]


def test_the_gil_is_released_while_a_sequence_runs(python_run):
    # The main thread went on running Python while the run took seconds (1 ms per tick).
    assert python_run["ticks"] > 50, python_run["ticks"]


def test_write_trajectory_of_the_arrays_gives_the_cli_file(synthetic, python_run, tmp_path):
    slam = python_run["slam"]
    traj = slam.trajectory()
    assert traj.shape == (60, 8) and traj.dtype == np.float64
    voom.write_trajectory(tmp_path / "trajectory.txt", traj)
    assert (tmp_path / "trajectory.txt").read_bytes() == (synthetic["cli"] / "trajectory.txt").read_bytes()
    slam.save_trajectory(tmp_path / "keyframes.txt", keyframes=True)
    assert (tmp_path / "keyframes.txt").read_bytes() == (synthetic["cli"] / "keyframes.txt").read_bytes()
    # The file read back is the arrays to the writer's precision.
    back = voom.read_trajectory(synthetic["cli"] / "trajectory.txt")
    assert back.shape == traj.shape
    assert np.abs(back[:, 1:] - traj[:, 1:]).max() < 1e-8
    assert np.abs(back[:, 0] - traj[:, 0]).max() < 1e-6


def test_track_with_numpy_frames_gives_the_cli_files(synthetic, tmp_path):
    seq = synthetic["seq"]
    sequence = voom.Sequence(seq)
    detections = voom.read_detections(seq / "detections.json")
    states = []
    with voom.System(seq / "camera.yaml", mapping="sequential", sequence_dir=seq) as slam:
        for i in range(len(sequence)):
            e = sequence.entry(i)
            color, depth = sequence.color(i), sequence.depth(i)
            assert color.dtype == np.uint8 and color.shape == (480, 640, 3)
            assert depth.dtype == np.uint16 and depth.shape == (480, 640)
            # Alternate the two depth kinds the API takes: raw uint16 and float32 metres.
            if i % 2:
                # The reader's conversion (cv::Mat::convertTo): times the float reciprocal.
                depth = depth.astype(np.float32) * np.float32(1.0 / slam.camera["depth_map_factor"])
            # Every third frame handed over as RGB.
            if i % 3 == 0:
                color, order = np.ascontiguousarray(color[:, :, ::-1]), "rgb"
            else:
                order = "bgr"
            states.append(slam.track(color, depth, e["timestamp"], detections.get(os.path.basename(e["rgb_path"])),
                                     depth_timestamp=e["depth_timestamp"], rgb_path=e["rgb_path"],
                                     depth_path=e["depth_path"], color_order=order))
            if i == 0:
                assert slam.current_pose() is not None
    assert states[0] == voom.TrackState.OK and all(s != voom.TrackState.LOST for s in states)
    assert states[-1].label == "ok"
    slam.save_outputs(tmp_path)
    assert_same_files(synthetic["cli"], tmp_path, "track()")


def test_the_readme_python_example_runs(synthetic, tmp_path, monkeypatch, capsys):
    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    found = re.search(r"^## Python.*?^```python\n(.*?)^```", readme, re.S | re.M)
    assert found, "README.md has no ```python block in its Python section"
    code = found.group(1).replace("/tmp/synth", str(synthetic["seq"]))
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md (Python example)", "exec"), {})
    out = capsys.readouterr().out
    assert re.search(r"^\d+ points saved$", out, re.M), out
    rmse = float(re.search(r"^ATE RMSE (\S+)$", out, re.M).group(1))
    assert 0 < rmse < 0.02, out
    assert (tmp_path / "map.voom").is_file()


# ---------------------------------------------------------------------------------------
# Readers and the map file.

def test_readers_give_arrays(python_run):
    slam = python_run["slam"]
    times, poses = slam.trajectory_matrices()
    traj = slam.trajectory()
    assert poses.shape == (60, 4, 4) and np.array_equal(times, traj[:, 0])
    assert np.allclose(poses[:, 3], [0, 0, 0, 1]) and np.array_equal(poses[:, :3, 3], traj[:, 1:4])
    kf = slam.keyframes()
    n = len(kf["ids"])
    assert n > 2 and kf["poses"].shape == (n, 4, 4) and kf["tum"].shape == (n, 8)
    assert np.array_equal(kf["tum"], slam.keyframe_trajectory())
    pts = slam.map_points()
    m = len(pts["ids"])
    assert m > 100 and pts["positions"].shape == (m, 3) and pts["colors"].dtype == np.uint8
    assert np.array_equal(slam.points(), pts["positions"])
    obj = slam.objects()
    k = len(obj["ids"])
    assert k >= 5 and obj["centers"].shape == (k, 3) and obj["axes"].shape == (k, 3)
    assert obj["rotations"].shape == (k, 4) and obj["rotation_matrices"].shape == (k, 3, 3)
    r = obj["rotation_matrices"]
    assert np.allclose(r @ r.transpose(0, 2, 1), np.eye(3))
    assert (obj["axes"] > 0).all() and len(obj["map_points"]) == k
    assert slam.state == voom.TrackState.OK and slam.is_shutdown


def test_load_map_round_trip(python_run, tmp_path):
    slam = python_run["slam"]
    slam.save_map(tmp_path / "map.voom")
    assert (tmp_path / "map.voom").read_bytes() == (python_run["out"] / "map.voom").read_bytes()
    loaded = voom.load_map(str(tmp_path / "map.voom"))
    assert "keyframes" in repr(loaded)
    for name, live in [("keyframes", slam.keyframes()), ("map_points", slam.map_points()),
                       ("objects", slam.objects())]:
        back = getattr(loaded, name)()
        assert back.keys() == live.keys(), name
        for key, value in live.items():
            if isinstance(value, np.ndarray):
                assert value.dtype == back[key].dtype and np.array_equal(value, back[key]), f"{name}[{key}]"
            elif key == "map_points":
                assert all(np.array_equal(a, b) for a, b in zip(value, back[key])), f"{name}[{key}]"
            else:
                assert value == back[key], f"{name}[{key}]"
    assert np.array_equal(loaded.keyframe_trajectory(), slam.keyframe_trajectory())
    # Every tracked frame at its final pose: trajectory.txt's rows, with the frames' images.
    frames = loaded.frames()
    assert np.allclose(frames["tum"], np.loadtxt(python_run["out"] / "trajectory.txt"), atol=1e-6)
    assert frames["poses"].shape == (len(frames["tum"]), 4, 4) and frames["rgb_paths"][0].startswith("rgb/")
    assert loaded.covisibility().shape[1] == 3 and len(loaded.covisibility()) > 0
    assert loaded.camera["width"] == 640 and loaded.sequence_dir
    # The in-memory map, and the loaded one saved again, are the same file.
    slam.map().save(tmp_path / "again.voom")
    loaded.save(tmp_path / "loaded.voom")
    for name in ["again.voom", "loaded.voom"]:
        assert (tmp_path / name).read_bytes() == (tmp_path / "map.voom").read_bytes(), name


# ---------------------------------------------------------------------------------------
# Evaluation: the numbers of `voom eval`.

def test_ate_and_rpe_equal_voom_eval_on_the_synthetic_run(synthetic):
    gt, est = synthetic["seq"] / "groundtruth.txt", synthetic["cli"] / "trajectory.txt"
    for align in ["se3", "sim3"]:
        cli = voom_eval_json("--groundtruth", gt, "--estimate", est, "--align", align, "--rpe-delta", "10f")
        for label, a, b in [("paths", gt, est), ("arrays", np.loadtxt(gt), np.loadtxt(est)),
                            ("read_trajectory", voom.read_trajectory(gt), voom.read_trajectory(est))]:
            ate = voom.ate(a, b, align=align)
            assert_ate_equal(ate, cli["ate"], f"{align} {label}")
            assert ate["errors"].shape == (ate["pairs"],)
            assert_close(float(np.sqrt(np.mean(ate["errors"] ** 2))), ate["rmse"], "rmse of the errors", 1e-15)
            rpe = voom.rpe(a, b, delta="10f", scale=ate["scale"])
            for key in RPE_KEYS:
                assert_close(rpe[key], cli["rpe"][key], f"{align} {label} rpe.{key}")


def test_ate_equals_voom_eval_on_the_tum_fixture(data_dir):
    fixtures = data_dir / "eval_fixtures" if data_dir else None
    if not fixtures or not fixtures.is_dir():
        pytest.skip("no eval fixtures in the shared data (VOOM_DATA_DIR)")
    gt, est = fixtures / "freiburg1_xyz-groundtruth.txt", fixtures / "freiburg1_xyz-rgbdslam.txt"
    cli = voom_eval_json("--groundtruth", gt, "--estimate", est)
    ate = voom.ate(gt, est)
    assert_ate_equal(ate, cli["ate"], "fr1_xyz")
    assert_ate_equal(voom.ate(str(gt), np.loadtxt(est)), cli["ate"], "fr1_xyz array")
    # evaluate_ate.py's figure on this fixture (tests/eval checks the same to 1e-6 m).
    assert abs(ate["rmse"] - 0.013473) < 1e-6


# ---------------------------------------------------------------------------------------
# Bad input.

def test_bad_frames_raise_clear_errors_and_leave_the_system_usable(synthetic):
    seq = synthetic["seq"]
    sequence = voom.Sequence(seq)
    color, depth = sequence.color(0), sequence.depth(0)
    slam = voom.System(seq / "camera.yaml", mapping="sequential", objects=False)
    cases = [
        (color.astype(np.float32), depth, "expected dtype uint8"),
        (color[:, :, :2], depth, "expected shape H x W x 3"),
        (color[None], depth, "expected shape H x W x 3"),
        ([[1, 2, 3]], depth, "expected a numpy array"),
        (color, depth.astype(np.float64), "expected dtype uint16 (raw sensor units"),
        (color, depth.astype(np.int32), "got int32"),
        (color, np.stack([depth, depth], axis=2), "expected shape H x W"),
        (color[:240], depth, ""),       # the camera's size, checked by voom::System
        (color, depth[:, :320], ""),
    ]
    for c, d, words in cases:
        with pytest.raises(voom.InputError, match=re.escape(words)) as info:
            slam.track(c, d, 0.0)
        assert str(info.value)
        assert isinstance(info.value, ValueError)
    with pytest.raises(voom.InputError, match="color_order"):
        slam.track(color, depth, 0.0, color_order="rgba")
    with pytest.raises(voom.InputError, match=r"detections\[0\]: missing key 'bbox'"):
        slam.track(color, depth, 0.0, [{"category_id": 1, "detection_score": 0.9, "ellipse": [1, 2, 3, 4, 0]}])
    with pytest.raises(voom.InputError, match=r"detections\[0\].bbox: expected 4 numbers"):
        slam.track(color, depth, 0.0, [{"category_id": 1, "detection_score": 0.9, "bbox": [1, 2],
                                         "ellipse": [1, 2, 3, 4, 0]}])
    # Nothing above touched the map: the same frame now starts it.
    assert slam.state == voom.TrackState.NOT_INITIALISED
    assert slam.track(color, depth, 0.0, [voom.Detection(1, 0.9, [10, 10, 50, 50], [30, 30, 40, 40, 0])]) \
        == voom.TrackState.OK
    slam.shutdown()
    with pytest.raises(voom.UsageError):
        slam.track(color, depth, 1.0)


def test_missing_and_malformed_files_raise_errors_naming_them(synthetic, tmp_path):
    seq = synthetic["seq"]
    missing = tmp_path / "nothing_here"
    with pytest.raises(voom.ConfigError, match="nothing_here"):
        voom.System(missing / "camera.yaml")
    with pytest.raises(voom.ConfigError, match="mapping"):
        voom.System(seq / "camera.yaml", mapping="parallel")
    with pytest.raises(voom.ConfigError, match="Tracking.noSuchKey"):
        voom.System(seq / "camera.yaml", overrides={"Tracking.noSuchKey": 1})
    voom.System(seq / "camera.yaml", overrides={"Tracking.minTracked": 20, "Tracking.rollingShutterReadout": 0.0})
    with pytest.raises(voom.InputError, match="nothing_here"):
        voom.load_map(missing / "map.voom")
    (tmp_path / "bad.voom").write_bytes(b"not a map")
    with pytest.raises(voom.InputError, match="bad.voom"):
        voom.load_map(tmp_path / "bad.voom")
    with pytest.raises(voom.InputError, match="nothing_here"):
        voom.ate(missing / "gt.txt", seq / "groundtruth.txt")
    with pytest.raises(voom.InputError, match="N x 8"):
        voom.ate(np.zeros((5, 7)), seq / "groundtruth.txt")
    with pytest.raises(voom.InputError, match="zero quaternion"):
        voom.ate(np.zeros((5, 8)), seq / "groundtruth.txt")
    with pytest.raises(voom.InputError, match="delta '5x': unknown unit"):
        voom.rpe(seq / "groundtruth.txt", seq / "groundtruth.txt", delta="5x")
    with pytest.raises(voom.InputError, match="align"):
        voom.ate(seq / "groundtruth.txt", seq / "groundtruth.txt", align="affine")
    slam = voom.System(seq / "camera.yaml", mapping="sequential")
    with pytest.raises(voom.InputError, match="nothing_here"):
        slam.run_sequence(missing)
    with pytest.raises(voom.InputError, match="nothing_here"):
        slam.run_sequence(seq, detections=missing / "detections.json")
    with pytest.raises(voom.OutputError):
        slam.save_map(missing / "deeper" / "map.voom")
    # A callback's exception stops the run after that frame; the System stays usable.
    def stop(done, total):
        if done == 3:
            raise KeyError("stop here")
    with pytest.raises(KeyError, match="stop here"):
        slam.run_sequence(seq, max_frames=10, progress=stop)
    assert len(slam.trajectory()) == 3
    slam.shutdown()


def test_ctrl_c_stops_run_sequence_after_the_current_frame(synthetic):
    seq = synthetic["seq"]
    slam = voom.System(seq / "camera.yaml", mapping="sequential", objects=False)

    def interrupt(done, total):
        if done == 4:
            os.kill(os.getpid(), signal.SIGINT)

    previous = signal.signal(signal.SIGINT, signal.default_int_handler)  # ctest may start us with it ignored
    try:
        with pytest.raises(KeyboardInterrupt):
            slam.run_sequence(seq, max_frames=20, progress=interrupt)
    finally:
        signal.signal(signal.SIGINT, previous)
    assert 4 <= len(slam.trajectory()) <= 5
    slam.shutdown()
