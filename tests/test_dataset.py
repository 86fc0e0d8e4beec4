"""The dataset stage: seeded flights, exports other tools read, on a real Ray cluster, killed.

One tiny dataset (2 flights × 16 frames of 96 × 54 px, 1 sample) is rendered serially, and on
a real two-node Ray cluster started with ``ray start`` on 127.0.0.1 with one of its render
workers killed mid-job; the two must hold the same bytes. The cluster starts in a thread while
the serial dataset renders (``ray start`` spends its seconds waiting on Ray's processes) and is
stopped without waiting for ``ray stop`` (the process is reaped at exit).
"""

from __future__ import annotations

import atexit
import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import zipfile
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from pipeline.files.manifest import dataset_files, sha256_file
from pipeline.files.rundir import RunPaths, read_cam_index, read_csv
from pipeline.specs import DatasetBlock, load_dataset_spec
from pipeline.stages import dataset as D

pytestmark = [pytest.mark.bpy, pytest.mark.slow, pytest.mark.xdist_group("dataset")]

TINY = {
    "dataset": {"preset": "test", "seed": 7, "trajectories": ["hover", "aggressive"],
                "duration_s": 1.5, "shard_frames": 4, "recycle_frames": 32},  # one server a worker
    # a sparse lawn in a small disc: its 3-D tufts would cost more than these tiny frames
    # every ground-truth pass on, as configs/dataset.yaml has them
    "base": {"render": {"presets": {"test": {"width_px": 96, "height_px": 54, "samples": 1,
                                             "segmentation": True, "normals": True,
                                             "flow": True}}},
             "world": {"detail_radius_m": 4.0, "grass_tufts_m2": 100.0},
             "camera": {"stereo_baseline_m": 0.1},  # a stereo pair: cam1 beside cam0
             "vision": {"calibration": {"n_images": 20}}},  # (not the paper's 70: a tiny camera)
    "vary": [{"key": "world.sun_elevation_deg", "uniform": [30.0, 70.0]},
             {"key": "world.ground_texture", "choice": ["asphalt", "grass"]},
             {"key": "disturbances.wind.mean_W_m_s", "uniform": [[-2, -2, 0], [2, 2, 0]]}],
}  # fmt: skip
N_FLIGHTS, N_FRAMES = 2, 16
BIN = Path(sys.executable).parent


def write_spec(where: Path, data: dict = TINY) -> Path:
    where.mkdir(parents=True, exist_ok=True)
    path = where / "dataset.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def cli(*args: str, env: dict | None = None, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pipeline", "dataset", *args, "--no-progress"],
                          capture_output=True, text=True, env=env, timeout=timeout)  # fmt: skip


def manifest_files(out: Path) -> dict[str, str]:
    doc = yaml.safe_load((out / "manifest.yaml").read_text())
    return {f["path"]: f["sha256"] for f in doc["files"]}


def check_manifest(out: Path) -> dict[str, str]:
    """Every content file listed once with its true hash; every flight has all its frames."""
    files = manifest_files(out)
    on_disk = {p.relative_to(out).as_posix() for p in dataset_files(out)}
    assert set(files) == on_disk
    for rel, sha in files.items():
        assert sha256_file(out / rel) == sha, rel
    for k in range(N_FLIGHTS):
        paths = RunPaths(out / "flights" / f"flight-{k:04d}")
        t, names = read_cam_index(paths.cam)
        assert len(t) == N_FRAMES
        pngs = sorted(p.name for p in paths.cam_frames.glob("*"))
        assert pngs == sorted(names)  # nothing missing, nothing extra, no temporaries
        assert len(list(paths.depth_frames.glob("*"))) == N_FRAMES
        for cam in (paths, paths.for_camera(1)):  # cam0 and its stereo partner
            assert sorted(p.name for p in cam.cam_frames.glob("*")) == sorted(names)
            assert read_cam_index(cam.cam)[0].tolist() == t.tolist()
            assert cam.cam_sensor.relative_to(out).as_posix() in files
            for folder in cam.pass_folders:  # each pass: a file a frame, hashed in the manifest
                assert len(list(folder.glob("*"))) == N_FRAMES, folder
                assert (folder.parent / "sensor.yaml").relative_to(out).as_posix() in files
    assert not list(out.rglob(".tmp-*"))
    return files


@pytest.fixture(scope="module")
def serial(tmp_path_factory: pytest.TempPathFactory, _cluster: _Cluster | None) -> Path:
    where = tmp_path_factory.mktemp("serial")
    out = where / "out"
    proc = cli("--config", str(write_spec(where)), "--out", str(out),
               "--flights", str(N_FLIGHTS), "--serial")  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    return out


def test_flights_are_seeded_by_index_and_vary(tmp_path: Path) -> None:
    spec = load_dataset_spec(write_spec(tmp_path))
    three = D.resolve_flights(spec, "tiny", 3, "test", None)
    one = D.resolve_flights(spec, "tiny", 1, "test", None)
    assert one[0].record() == three[0].record()  # flight 0 does not depend on the count
    assert [f.trajectory for f in three] == ["hover", "aggressive", "hover"]
    assert len({f.seed for f in three}) == 3
    elev = [f.cfg.world.sun_elevation_deg for f in three]
    assert len(set(elev)) == 3 and all(30.0 <= e <= 70.0 for e in elev)
    wind = np.array([f.cfg.disturbances.wind.mean_W_m_s for f in three])
    assert np.all(np.abs(wind[:, :2]) <= 2.0) and np.all(wind[:, 2] == 0.0)
    assert len({tuple(w) for w in wind}) == 3


@pytest.mark.parametrize(
    "change, message",
    [
        ({"vary": [{"key": "world.sun_elevation_deg"}]}, "exactly one of uniform or choice"),
        ({"vary": [{"key": "world.sun_elevation_deg", "uniform": [80, 10]}]}, "below low"),
        ({"vary": [{"key": "world.sun_colour", "uniform": [0, 1]}]}, "sun_colour"),
        ({"vary": [{"key": "world.sun_elevation_deg", "uniform": [0, 120]}]}, "sun_elevation_deg"),
        ({"dataset": {**TINY["dataset"], "trajectories": ["loop"]}}, "loop"),
        ({"dataset": {**TINY["dataset"], "shard_frames": 0}}, "shard_frames"),
        (
            {"base": {**TINY["base"], "controller": {"feedback": "vision"}}},
            "flight 0: render.presets.test.flow with controller.feedback: vision",
        ),
        ({"dataset": {**TINY["dataset"], "calibration": "guess"}}, "rendered or synthetic"),
    ],
)
def test_a_bad_dataset_file_is_one_line_and_writes_nothing(tmp_path, change, message) -> None:
    out = tmp_path / "out"
    proc = cli("--config", str(write_spec(tmp_path, {**TINY, **change})), "--out", str(out),
               "--flights", "3", "--serial")  # fmt: skip
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1 and message in proc.stderr
    assert "Traceback" not in proc.stderr and not out.exists()


def test_another_dataset_in_the_directory_is_refused(serial: Path, tmp_path: Path) -> None:
    other = {**TINY, "dataset": {**TINY["dataset"], "seed": 8}}
    before = manifest_files(serial)
    proc = cli("--config", str(write_spec(tmp_path, other)), "--out", str(serial),
               "--flights", "2", "--serial")  # fmt: skip
    assert proc.returncode == 2 and "holds another dataset" in proc.stderr
    assert manifest_files(serial) == before


def test_serial_dataset_manifest_and_resume(serial: Path, tmp_path: Path) -> None:
    files = check_manifest(serial)
    doc = yaml.safe_load((serial / "manifest.yaml").read_text())
    assert [f["frames"] for f in doc["flights"]] == [N_FRAMES] * N_FLIGHTS
    assert doc["provenance"]["packages"]["bpy"] == "5.0.1"
    # a partial copy (frames deleted, no manifest) renders exactly the missing frames again
    copy = tmp_path / "copy"
    shutil.copytree(serial, copy)
    (copy / "manifest.yaml").unlink()
    shutil.rmtree(copy / ".cache" / "done")
    gone = sorted((copy / "flights" / "flight-0001" / "mav0" / "cam0" / "data").glob("*.png"))[3:8]
    for p in gone:
        p.unlink()
    proc = cli("--config", str(write_spec(tmp_path / "spec")), "--out", str(copy),
               "--flights", "2", "--serial")  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert f"({len(gone)} rendered" in proc.stdout
    assert manifest_files(copy) == files


def test_frames_developed_by_the_workers_equal_the_develop_stage(serial, tmp_path) -> None:
    from pipeline.stages.develop import develop_run

    copy = tmp_path / "flight"
    shutil.copytree(serial / "flights" / "flight-0001", copy)
    develop_run(copy, progress=False)
    for p in sorted((copy / "mav0" / "cam0").rglob("*.png")) + [copy / "mav0/cam0/develop.yaml"]:
        mine = serial / "flights" / "flight-0001" / p.relative_to(copy)
        assert p.read_bytes() == mine.read_bytes(), p.name


def test_exports_kalibr_annotations(serial: Path) -> None:
    root = serial / "flights" / "flight-0001"
    cam = yaml.safe_load((root / "mav0" / "cam0" / "sensor.yaml").read_text())
    camchain = yaml.safe_load((root / "kalibr" / "camchain.yaml").read_text())
    chain = camchain["cam0"]
    assert chain["camera_model"] == "pinhole" and chain["distortion_model"] == "radtan"
    assert chain["intrinsics"] == cam["intrinsics"] and chain["resolution"] == [96, 54]
    T_BS = np.array(cam["T_BS"]["data"]).reshape(4, 4)
    np.testing.assert_allclose(np.array(chain["T_cam_imu"]) @ T_BS, np.eye(4), atol=1e-12)
    # the stereo partner: its T_cn_cnm1 is the true baseline, and agrees with both sensor.yaml
    cam1 = yaml.safe_load((root / "mav0" / "cam1" / "sensor.yaml").read_text())
    T_BS1 = np.array(cam1["T_BS"]["data"]).reshape(4, 4)
    T10 = np.array(camchain["cam1"]["T_cn_cnm1"])
    assert np.linalg.norm(T10[:3, 3]) == pytest.approx(0.1, abs=1e-12)
    assert camchain["cam0"]["cam_overlaps"] == [1] and camchain["cam1"]["cam_overlaps"] == [0]
    np.testing.assert_allclose(T10, np.linalg.inv(T_BS1) @ T_BS, atol=1e-12)
    imu = yaml.safe_load((root / "kalibr" / "imu.yaml").read_text())
    euroc = yaml.safe_load((root / "mav0" / "imu0" / "sensor.yaml").read_text())
    for key in ("accelerometer_noise_density", "accelerometer_random_walk",
                "gyroscope_noise_density", "gyroscope_random_walk"):  # fmt: skip
        assert imu[key] == euroc[key]
    assert imu["update_rate"] == euroc["rate_hz"] == 100.0
    target = yaml.safe_load((root / "kalibr" / "target.yaml").read_text())
    assert (target["targetCols"], target["targetRows"], target["rowSpacingMeters"]) == (7, 5, 0.1)
    # the annotated corners: the pinhole projection of the board through the annotated pose
    fx, fy, cx, cy = cam["intrinsics"]
    poses = np.loadtxt(root / "annotations" / "camera_poses.csv", delimiter=",")
    corners = np.loadtxt(root / "annotations" / "corners.csv", delimiter=",")
    assert len(corners) == len(poses) * 35
    from pipeline.board import board_corners_true_W
    from pipeline.config import load_config
    from pipeline.geometry import quat_to_rotmat

    X_W = board_corners_true_W(load_config().board)  # the curled print's true corners
    n_visible = 0
    for row in poses:
        R, p = quat_to_rotmat(row[4:8]), row[1:4]
        X_C = (X_W - p) @ R  # R^T (X - p)
        uv = np.c_[fx * X_C[:, 0] / X_C[:, 2] + cx, fy * X_C[:, 1] / X_C[:, 2] + cy]
        mine = corners[corners[:, 0] == row[0]]
        np.testing.assert_allclose(mine[:, 2:4], uv, atol=1e-9)
        inside = (uv[:, 0] >= -0.5) & (uv[:, 0] < 95.5) & (uv[:, 1] >= -0.5) & (uv[:, 1] < 53.5)
        assert np.array_equal(mine[:, 5] == 1, inside & (X_C[:, 2] > 0))
        n_visible += int(inside.sum())
    assert 0 < n_visible < len(corners)  # the aggressive flight takes the board out of view


def test_rosbag_reads_back(serial: Path) -> None:
    from rosbags.highlevel import AnyReader

    from pipeline.files.exr import read_exr_channels
    from pipeline.files.rosbag import world_to_geodetic

    root = serial / "flights" / "flight-0000"
    paths = RunPaths(root)
    want = {
        "/cam0/image_raw": read_cam_index(paths.cam)[0],
        "/cam0/camera_info": read_cam_index(paths.cam)[0],
        "/imu0": read_csv(paths.imu, 6)[0],
        "/mag0": read_csv(paths.mag, 3)[0],
        "/gps0/fix": read_csv(paths.gps, 6)[0],
        "/groundtruth/pose": read_csv(paths.groundtruth, 16)[0],
        **{f"/cam{k}/{topic}": read_cam_index(paths.cam)[0] for k in (0, 1) for topic in
           ("segmentation", "instances", "normals", "flow")},
        "/cam1/image_raw": read_cam_index(paths.cam)[0],
        "/cam1/camera_info": read_cam_index(paths.cam)[0],
    }  # fmt: skip
    got: dict[str, list[int]] = {k: [] for k in want}
    gps = read_csv(paths.gps, 6)[1]
    with AnyReader([root / "rosbag"]) as reader:
        for conn, t, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            assert stamp == t
            got[conn.topic].append(t)
            if conn.topic == "/cam0/image_raw" and len(got[conn.topic]) == 1:
                png = cv2.imread(str(paths.frame(t)), cv2.IMREAD_COLOR)[..., ::-1]
                img = np.frombuffer(bytes(msg.data), np.uint8).reshape(msg.height, msg.width, 3)
                assert msg.encoding == "rgb8" and np.array_equal(img, png)
            if conn.topic in ("/cam0/instances", "/cam0/flow") and len(got[conn.topic]) == 2:
                # the passes' images are their files' pixels (a frame with both neighbours)
                if conn.topic == "/cam0/instances":
                    want_px = cv2.imread(str(paths.pass_files(t)[1]), cv2.IMREAD_UNCHANGED)
                    got_px = np.frombuffer(bytes(msg.data), "<u2").reshape(want_px.shape)
                else:
                    ch = read_exr_channels(paths.pass_files(t)[3])
                    want_px = np.stack([ch["forward_dx"], ch["forward_dy"], ch["backward_dx"],
                                        ch["backward_dy"]], -1)  # fmt: skip
                    got_px = np.frombuffer(bytes(msg.data), "<f4").reshape(want_px.shape)
                    assert msg.encoding == "32FC4" and np.isfinite(got_px).all()
                assert msg.step * msg.height == len(msg.data) and np.array_equal(got_px, want_px)
            if conn.topic == "/cam1/camera_info" and len(got[conn.topic]) == 1:
                assert msg.p[3] == pytest.approx(-msg.k[0] * 0.1)  # Tx = -fx B: the right camera
            if conn.topic == "/gps0/fix" and len(got[conn.topic]) == 1:
                lla = world_to_geodetic(gps[:1, :3], tuple(TINY_ORIGIN))[0]
                assert (msg.latitude, msg.longitude, msg.altitude) == pytest.approx(tuple(lla))
    for topic, t in want.items():
        assert got[topic] == [int(x) for x in t], topic


TINY_ORIGIN = DatasetBlock().gps_origin_lat_lon_alt


def test_geodetic_conversion_is_metric() -> None:
    from pipeline.files.rosbag import world_to_geodetic

    lat0, lon0, _ = TINY_ORIGIN
    lla = world_to_geodetic(np.array([[1000.0, 0, 5], [0, 1000.0, 0]]), TINY_ORIGIN)
    # 1 km north ≈ 0.00904° of latitude at 23.6° S; 1 km west ≈ 0.00983° of longitude
    assert lla[0, 0] - lat0 == pytest.approx(1000 / 110_700.0, rel=2e-3)
    assert lon0 - lla[1, 1] == pytest.approx(1000 / 102_000.0, rel=3e-3)
    assert lla[0, 2] == TINY_ORIGIN[2] + 5


def test_evo_reads_the_flight(serial: Path, tmp_path: Path) -> None:
    root = serial / "flights" / "flight-0001"
    gt_csv = root / "mav0" / "state_groundtruth_estimate0" / "data.csv"
    traj = subprocess.run([str(BIN / "evo_traj"), "euroc", str(gt_csv)], capture_output=True,
                          text=True, cwd=tmp_path)  # fmt: skip
    n_gt = len(read_csv(gt_csv, 16)[0])
    assert traj.returncode == 0 and f"{n_gt} poses" in traj.stdout, traj.stdout + traj.stderr
    evaluate = [sys.executable, "-m", "pipeline", "evaluate", "--run", str(root)]
    ev = subprocess.run([*evaluate, "--vision", "none", "--no-plots"], capture_output=True,
                        text=True)  # fmt: skip
    assert ev.returncode == 0, ev.stderr
    est = root / "estimates" / "gps_ekf.tum"
    zip_path = tmp_path / "ape.zip"
    ape = subprocess.run([str(BIN / "evo_ape"), "tum", str(root / "tum" / "groundtruth.tum"),
                          str(est), "--save_results", str(zip_path)],
                         capture_output=True, text=True, cwd=tmp_path)  # fmt: skip
    assert ape.returncode == 0, ape.stdout + ape.stderr
    with zipfile.ZipFile(zip_path) as z:
        rmse = json.loads(z.read("stats.json"))["rmse"]
    gt = np.loadtxt(root / "tum" / "groundtruth.tum")
    e = np.loadtxt(est)
    common, ig, ie = np.intersect1d(gt[:, 0], e[:, 0], return_indices=True)
    assert len(common) > 10
    mine = float(np.sqrt(np.mean(np.sum((gt[ig, 1:4] - e[ie, 1:4]) ** 2, axis=1))))
    assert rmse == pytest.approx(mine, rel=1e-9)


def test_the_render_server_gives_blender_render_bytes(tmp_path: Path) -> None:
    """Frames rendered in shards by a RenderWorker's server equal ``python -m blender.render``'s,
    and a bad request is a one-line error, not a dead worker."""
    from pipeline.config import REPO_ROOT, load_config
    from pipeline.stages.common import RenderFailed
    from pipeline.stages.render_worker import RenderWorker, RunInputs, Shard, WorldFile
    from tests.renderutil import pose_run, render_cli

    # the default world (the committed .blend both renderers open): the spec's render keys only
    cfg = load_config(overrides={"imaging": {"enabled": False}, "render": TINY["base"]["render"]})
    poses = [(np.array([0.05 * k, 0.0, 1.5]), np.array([1.0, 0.0, 0.0, 0.0])) for k in range(5)]
    whole = pose_run(tmp_path / "whole", cfg, poses)
    proc = render_cli("--run", str(whole), "--quality", "test")
    assert proc.returncode == 0, proc.stderr
    world = WorldFile("default", (REPO_ROOT / "scenes" / "world.blend").read_bytes())
    t = [int(x) for x in read_cam_index(RunPaths(whole).cam)[0]]
    inputs = RunInputs.read("poses", pose_run(tmp_path / "shards", cfg, poses))
    worker = RenderWorker(threads=1, recycle_frames=3)
    try:
        got = {}
        for i, chunk in enumerate((t[0:2], t[2:5])):  # the server restarts after 3 frames
            res = worker.render(Shard(i, "poses", "test", tuple(chunk)), inputs, world)
            assert [int(r[0]) for r in res.rows] == chunk
            got.update(dict(res.files))
        with pytest.raises(RenderFailed, match="is not a frame of the run"):
            worker.render(Shard(2, "poses", "test", (123,)), inputs, world)
    finally:
        worker.close()
    paths = RunPaths(whole)
    for ts in t:
        for p in (paths.frame(ts), paths.depth(ts)):
            assert got[p.relative_to(whole).as_posix()] == p.read_bytes(), p.name
    assert got["mav0/cam0/render.yaml"] == paths.render_log.with_name("render.yaml").read_bytes()


# ---------------------------------------------------------------------------------------------
# A real Ray cluster on 127.0.0.1: a head and one more worker node


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class _Cluster:
    """A two-node Ray cluster on 127.0.0.1 (``ray start --head``, then a second node), started
    in a thread: each ``ray start`` waits some 6 s on Ray's processes, which the serial
    dataset's render overlaps."""

    def __init__(self) -> None:
        # workers at nice 0, not Ray's 15: beside the suite's other worker they were starved
        # (a kill-and-resume job 130 s instead of 17 on three xdist workers)
        token = secrets.token_hex(32)
        self.env = {**os.environ, "RAY_AUTH_TOKEN": token, "RAY_worker_niceness": "0"}
        port = _free_port()
        self.address = f"127.0.0.1:{port}"
        self.ray = str(BIN / "ray")
        common = ["--node-ip-address=127.0.0.1", "--num-cpus=1", "--disable-usage-stats"]
        head = [self.ray, "start", "--head", f"--port={port}", "--include-dashboard=false"]
        self.cmds = [[*head, *common], [self.ray, "start", f"--address={self.address}", *common]]
        self.error: str | None = None
        self.thread = threading.Thread(target=self._start, daemon=True)
        self.thread.start()

    def _start(self) -> None:
        try:
            for cmd in self.cmds:
                proc = subprocess.run(cmd, capture_output=True, text=True, env=self.env,
                                      timeout=120)  # fmt: skip
                if proc.returncode != 0:
                    self.error = proc.stdout + proc.stderr
                    return
        except (OSError, subprocess.SubprocessError) as e:
            self.error = repr(e)

    def ready(self) -> tuple[str, dict]:
        self.thread.join()
        assert self.error is None, self.error
        return self.address, self.env

    def stop(self) -> None:
        self.thread.join()
        stop = subprocess.Popen([self.ray, "stop", "--force"], env=self.env,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
        atexit.register(stop.wait)  # its seconds of waiting overlap the tests after this module


@pytest.fixture(scope="module")
def _cluster(request: pytest.FixtureRequest):
    """The cluster, started as the module's first fixture if a selected test needs it."""
    wanted = any(item.get_closest_marker("ray") and item.module is request.module
                 for item in request.session.items)  # fmt: skip
    cluster = _Cluster() if wanted else None
    yield cluster
    if cluster is not None:
        cluster.stop()


@pytest.fixture
def ray_cluster(_cluster: _Cluster | None) -> tuple[str, dict]:
    assert _cluster is not None
    return _cluster.ready()


def _server_pids() -> list[tuple[int, int]]:
    """(pid, parent pid) of every running ``blender.serve`` process a Ray actor started (not
    another test's or another job's on the same machine)."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            cmd = (d / "cmdline").read_bytes().split(b"\0")
            ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            parent = Path(f"/proc/{ppid}/cmdline").read_bytes()
        except (OSError, IndexError, ValueError):
            continue
        if b"blender.serve" in cmd and parent.startswith(b"ray::"):
            out.append((int(d.name), ppid))
    return out


def _gone(pid: int) -> bool:
    """The process has exited (a zombie its parent has not reaped yet counts as gone)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "Z"
    except OSError:
        return True


@pytest.mark.ray
def test_a_ray_cluster_renders_the_serial_bytes_though_a_worker_is_killed(
    serial, ray_cluster, tmp_path
):
    """One dataset job on the two-node cluster, one of its render workers killed (SIGKILL) once
    two frames are on disk: the job, on 2 workers, completes with the serial dataset's bytes, and
    the killed shard's frames are in the log once."""
    address, env = ray_cluster
    out = tmp_path / "out"
    job = subprocess.Popen(
        [sys.executable, "-m", "pipeline", "dataset", "--config", str(write_spec(tmp_path)),
         "--out", str(out), "--flights", str(N_FLIGHTS), "--address", address, "--workers", "2",
         "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
    )  # fmt: skip
    killed = None
    deadline = time.monotonic() + 300
    while killed is None and time.monotonic() < deadline and job.poll() is None:
        frames = list((out / "flights").glob("*/mav0/cam0/data/*.png")) if out.exists() else []
        servers = _server_pids()
        if len(frames) >= 2 and servers:
            killed = servers[0][1]  # the Ray actor process that owns this render server
            os.kill(killed, signal.SIGKILL)
        time.sleep(0.05)
    stdout, stderr = job.communicate(timeout=600)
    assert killed is not None, "the job ended before a worker could be killed"
    assert job.returncode == 0, stderr
    assert "on 2 workers" in stdout
    assert check_manifest(out) == manifest_files(serial)
    assert _gone(killed)
    rows = (out / "logs" / "render.csv").read_text().splitlines()[1:]
    # the shard in flight was sent again ("retrying"), or, had the kill fallen between two
    # shards, the worker Ray restarted rendered some (a third host:pid in the log)
    assert "retrying" in stderr or len({ln.rsplit(",", 1)[1] for ln in rows}) >= 3, stderr
    frames = {tuple(ln.split(",")[:2]) for ln in rows}  # (flight, timestamp)
    assert len(frames) == len(rows) == N_FLIGHTS * N_FRAMES  # the killed shard's frames: once


class _Call:
    """A finished Ray call as the pool sees it: ``get`` gives its value or raises its error."""

    def __init__(self, run) -> None:
        self.run = run


class _OneNodeRay:
    """Ray's ``wait`` and ``get`` over finished calls, oldest first: the pool's dispatch policy
    alone (the real cluster's kills are the tests above and below)."""

    def wait(self, refs: list[_Call], num_returns: int) -> tuple[list[_Call], list[_Call]]:
        return refs[:num_returns], refs[num_returns:]

    def get(self, ref: _Call):
        return ref.run()


class _RestartingActor:
    """An actor whose next ``down`` calls (tasks or pings) fail as Ray's do while it restarts."""

    def __init__(self, down: int) -> None:
        self.down, self.pings = down, 0

    def call(self, value: str) -> _Call:
        from ray.exceptions import ActorUnavailableError

        def run() -> str:
            if self.down > 0:
                self.down -= 1
                raise ActorUnavailableError("restarting", None)
            return value

        return _Call(run)

    @property
    def info(self):
        from types import SimpleNamespace

        def ping() -> _Call:
            self.pings += 1
            return self.call("info")

        return SimpleNamespace(remote=ping)


def _pool(actors: list[_RestartingActor]):
    from pipeline.stages.render_pool import RayPool

    pool = object.__new__(RayPool)  # (no cluster: the dispatch reads only these two)
    pool.ray, pool.actors = _OneNodeRay(), actors
    return pool


@pytest.mark.ray
def test_the_local_ray_instance_runs_its_workers_at_normal_priority(monkeypatch) -> None:
    """The pool's own local Ray instance (no ``--address``) is a new one, even while the test
    cluster runs, and runs its render workers at nice 0, not Ray's 15 (beside other work they
    got a few percent of the CPU)."""
    from pipeline.stages.render_pool import RayPool

    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    pool = RayPool(1, 1, 32, None)
    try:
        ray = pool.ray
        assert ray.get(ray.remote(lambda: os.nice(0)).remote()) == os.nice(0) == 0
        assert ray.get(pool.actors[0].info.remote())["provenance"]
    finally:
        pool.close()


def test_a_restarting_worker_gets_no_work_until_it_answers(monkeypatch) -> None:
    """A killed worker is unavailable for a while (seconds on a loaded machine) and fails every
    task sent to it meanwhile: its item is retried once, the worker is pinged until it answers
    and only then given work, so a slow restart does not spend the item's four attempts (a
    two-node job under load failed so: "flight-0000 failed 4 times (ActorUnavailableError)");
    a worker that never comes back ends the job with one line once no other is left."""
    import pipeline.stages.render_pool as P

    monkeypatch.setattr(P, "RESTART_PAUSE_S", 0.0)
    slow = _RestartingActor(down=6)  # the task sent to it, then five pings
    done: list[str] = []
    _pool([slow])._dispatch(["a", "b"], lambda actor, item: actor.call(item),
                            lambda actor, item, result: done.append(result), str)  # fmt: skip
    assert done == ["b", "a"] and slow.pings == 6 and slow.down == 0  # a: once more, last
    monkeypatch.setattr(P, "RESTART_WAIT_S", 0.0)
    with pytest.raises(P.RenderFailed, match="every Ray worker is unreachable"):
        _pool([_RestartingActor(down=100)])._dispatch(
            ["a"], lambda actor, item: actor.call(item), lambda *a: None, str)  # fmt: skip


def test_a_workers_render_inputs_draw_the_vehicle_as_the_run_does(hover_run, tmp_path) -> None:
    """A render worker gets the run's motor forces too: its plan draws the vehicle with the
    propellers the run's own plan turns (without them a dataset's frames had no vehicle)."""
    from pipeline.files.renderplan import plan_render
    from pipeline.stages.render_worker import RunInputs

    run = hover_run(1.0)
    inputs = RunInputs.read("h", run)
    assert "mav0/truth0/data.csv" in inputs.files
    staged = tmp_path / "h"
    for rel, data in inputs.files.items():
        (staged / rel).parent.mkdir(parents=True, exist_ok=True)
        (staged / rel).write_bytes(data)
    mine, theirs = plan_render(staged, "test"), plan_render(run, "test")
    assert all(f.vehicle_keys for f in mine.frames)
    for a, b in zip(mine.frames, theirs.frames):
        assert all(np.array_equal(x[2], y[2]) for x, y in zip(a.vehicle_keys, b.vehicle_keys))


# ---------------------------------------------------------------------------------------------
# Closed-loop flights (controller.feedback: vision): one flight per worker, its own server

LOOP = {
    "dataset": {"preset": "test", "seed": 3, "trajectories": ["hover", "random"],
                "duration_s": 0.3, "calibration": "synthetic", "rosbag": False},
    "base": {"controller": {"feedback": "vision"}, "sim": {"altitude_m": 1.6},
             "trajectories": {"random": {"position_range_m": 0.3}},  # above the ground
             "render": {"presets": {"test": {"width_px": 160, "height_px": 90}}},
             "vision": {"calibration": {"n_images": 20}}},
    "vary": [{"key": "disturbances.wind.mean_W_m_s", "uniform": [[-2, -2, 0], [2, 2, 0]]}],
}  # fmt: skip
#: a flown flight's records of its own wall-clock costs
LOOP_TIMINGS = ("fly.yaml", "loop.csv", "render.csv", "poses_timing.csv")


def loop_files(out: Path) -> dict[str, str]:
    """The manifest's files but those that hold wall-clock costs."""
    return {k: v for k, v in manifest_files(out).items() if not k.endswith(LOOP_TIMINGS)}


@pytest.fixture(scope="module")
def loop_serial(tmp_path_factory: pytest.TempPathFactory) -> Path:
    where = tmp_path_factory.mktemp("loop")
    out = where / "out"
    proc = cli("--config", str(write_spec(where, LOOP)), "--out", str(out), "--flights", "2",
               "--serial")  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    return out


def test_a_closed_loop_flight_of_a_dataset_is_the_fly_stages(loop_serial, tmp_path) -> None:
    """Each flight was flown on its frames (the poses reached its filter) and is the run
    ``pipeline fly`` makes of the same config: the same frames and ground truth, byte for byte;
    beside it the calibration its filter used; a rerun flies nothing again."""
    from pipeline.files.runconfig import resolve_config
    from pipeline.stages.fly import fly_run

    hover = yaml.safe_load((loop_serial / "flights" / "flight-0000" / "fly.yaml").read_text())
    assert hover["frames"] == 4 and hover["frames_found"] == 3, hover  # (the last: after it)
    flight = loop_serial / "flights" / "flight-0001"  # a random start (its GPS hides the board)
    record = yaml.safe_load((flight / "fly.yaml").read_text())
    assert record["calibration"] == "calibration.yaml" and (flight / "calibration.yaml").is_file()
    cfg = resolve_config(run_dir=flight).cfg
    alone = tmp_path / "alone"
    fly_run(cfg, "random", alone, preset="test", calibration=flight / "calibration.yaml",
            progress=False)  # fmt: skip
    frames = [f"mav0/cam0/data/{p.name}" for p in (flight / "mav0/cam0/data").glob("*.png")]
    assert len(frames) == 4
    for rel in ("config.yaml", "mav0/state_groundtruth_estimate0/data.csv", "mav0/imu0/data.csv",
                "mav0/onboard0/poses.csv", *frames):  # fmt: skip
        assert (alone / rel).read_bytes() == (flight / rel).read_bytes(), rel
    again = D.run_dataset(write_spec(tmp_path / "spec", LOOP), loop_serial, 2, serial=True,
                          progress=False)  # fmt: skip
    assert again.n_rendered == 0 and again.n_workers == 0  # nothing flown again, no worker


@pytest.mark.ray
def test_closed_loop_flights_on_a_ray_cluster_are_the_serial_ones(loop_serial, ray_cluster,
                                                                  tmp_path) -> None:  # fmt: skip
    """The two closed-loop flights flown at once by two workers of the two-node cluster, each
    rendering through its own server, one worker killed (SIGKILL) mid-flight: its flight is
    flown again, and the dataset holds the serial one's bytes."""
    address, env = ray_cluster
    out = tmp_path / "out"
    job = subprocess.Popen(
        [sys.executable, "-m", "pipeline", "dataset", "--config", str(write_spec(tmp_path, LOOP)),
         "--out", str(out), "--flights", "2", "--address", address, "--workers", "2",
         "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
    )  # fmt: skip
    killed, deadline, seen = None, time.monotonic() + 300, None
    while killed is None and time.monotonic() < deadline and job.poll() is None:
        servers = _server_pids()
        if servers and seen is None:
            seen = time.monotonic()
        if servers and seen is not None and time.monotonic() - seen > 1.0:  # into its flight
            killed = servers[0][1]  # the Ray actor flying it
            os.kill(killed, signal.SIGKILL)
        time.sleep(0.05)
    stdout, stderr = job.communicate(timeout=600)
    assert killed is not None, "the job ended before a worker could be killed"
    assert job.returncode == 0, stderr
    assert "on 2 workers" in stdout and "retrying" in stderr, stderr
    assert loop_files(out) == loop_files(loop_serial)
    assert _gone(killed)
    rows = (out / "logs" / "render.csv").read_text().splitlines()[1:]
    assert len(rows) == 8  # each flight's frames once: the killed flight's from its second try
