"""A rendered run as a ROS 2 bag, written with the ``rosbags`` package (no ROS install needed).

``rosbag/`` beside the run's ``mav0/`` (rosbag2 storage ``sqlite3``, metadata version 8: ROS 2
Jazzy and later play it with ``ros2 bag play``; ``rosbags-convert`` turns it into a ROS 1 bag
for Kalibr). Topics, all stamped with the run's own timestamps (ns since the start of the flight,
the EuRoC CSVs' and the TUM files' clock; header stamp = bag time):

=====================  ===========================  ==========================================
topic                  type                         content
=====================  ===========================  ==========================================
``/cam0/image_raw``    sensor_msgs/msg/Image        the frames, ``rgb8``, frame ``cam0``
``/cam0/camera_info``  sensor_msgs/msg/CameraInfo   true K, ``plumb_bob`` D (k1 k2 p1 p2 k3)
``/imu0``              sensor_msgs/msg/Imu          gyro [rad/s], accel [m/s^2], frame ``imu0``
                                                    (= body); no orientation (cov[0] = -1)
``/mag0``              sensor_msgs/msg/MagneticField  [T] (1 mG = 1e-7 T), frame ``imu0``
``/gps0/fix``          sensor_msgs/msg/NavSatFix    the GPS position as latitude, longitude,
                                                    altitude about the dataset's origin
``/groundtruth/pose``  geometry_msgs/msg/PoseStamped  body pose in ``world`` (every step)
=====================  ===========================  ==========================================

Each further camera of the rig (``camera.stereo_baseline_m``, ``camera.forward_camera``) has
``/camN/image_raw`` and ``/camN/camera_info`` too, frame ``camN``. With the preset's
ground-truth passes (``pipeline.passes``), per camera at the frames' stamps, as
``sensor_msgs/msg/Image``: ``/camN/segmentation`` (``mono8`` class ids) and ``/camN/instances``
(``mono16`` instance ids), ``/camN/normals`` (``32FC3``, camera frame), ``/camN/flow``
(``32FC4``: forward dx, dy, backward dx, dy [px]).

World to geodetic (:func:`world_to_geodetic`): W's x axis points to magnetic north, y west and
z up (the config's field ``mag_field_W_mG`` has no y component); a local tangent plane about
the origin with WGS-84 radii of curvature: exact to millimetres over the few metres flown.
Covariances are the sensor models' (σ², diagonal).
"""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from rosbags.rosbag2 import Writer
from rosbags.typesys import Stores, get_typestore

from pipeline.camera import rig_size
from pipeline.config import Config
from pipeline.errors import InputError
from pipeline.files import rundir
from pipeline.files.atomic import swap_directory, temporary_dir_beside
from pipeline.files.exports import IMU_TOPIC, cam_topic
from pipeline.files.exr import read_exr_channels
from pipeline.files.renderplan import RenderPlan
from pipeline.geometry import FloatArray
from pipeline.passes import PASSES

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
T = TYPESTORE.types
MAG_TOPIC, GPS_TOPIC, GT_TOPIC = "/mag0", "/gps0/fix", "/groundtruth/pose"
IMAGE, INFO = "sensor_msgs/msg/Image", "sensor_msgs/msg/CameraInfo"
TOPICS = {  # topic -> message type, in the order connections are made (cam0's, then the rest)
    cam_topic(0): IMAGE,
    "/cam0/camera_info": INFO,
    IMU_TOPIC: "sensor_msgs/msg/Imu",
    MAG_TOPIC: "sensor_msgs/msg/MagneticField",
    GPS_TOPIC: "sensor_msgs/msg/NavSatFix",
    GT_TOPIC: "geometry_msgs/msg/PoseStamped",
}
WGS84_A_M, WGS84_E2 = 6378137.0, 6.69437999014e-3


def bag_topics(plan: RenderPlan) -> dict[str, str]:
    """The bag's topics and their types: :data:`TOPICS`, each further camera's image and
    camera info, and every camera's passes that ``plan``'s preset writes."""
    topics = dict(TOPICS)
    n = rig_size(plan.cfg.camera)
    for k in range(1, n):
        topics.update({cam_topic(k): IMAGE, f"/cam{k}/camera_info": INFO})
    for k in range(n):
        for _, suffix, flag in PASSES:
            if getattr(plan.preset, flag):
                topics[f"/cam{k}/{suffix}"] = IMAGE
    return topics


def _image(t_ns: int, pixels: np.ndarray, encoding: str, frame_id: str) -> Any:
    """An Image message of ``pixels`` (H, W[, C]) in ``encoding``, little-endian."""
    a = np.ascontiguousarray(pixels)
    h, w = a.shape[:2]
    data = a.reshape(-1).view(np.uint8)
    return T[IMAGE](_header(t_ns, frame_id), h, w, encoding, 0, data.size // h, data)


def _camera_messages(
    plan: RenderPlan, paths: rundir.RunPaths, t_ns: int
) -> Iterator[tuple[int, str, Any]]:
    """Camera ``paths.camera``'s image, camera info and passes of the frame at ``t_ns``."""
    k, K = paths.camera, plan.intrinsics
    name, frame = f"cam{k}", paths.frame(t_ns)
    img = cv2.imread(str(frame), cv2.IMREAD_COLOR)
    if img is None:
        raise InputError(f"{frame}: missing or unreadable frame")
    yield t_ns, cam_topic(k), _image(t_ns, cv2.cvtColor(img, cv2.COLOR_BGR2RGB), "rgb8", name)
    Kmat = np.asarray(K.K, float)
    dist = np.asarray(plan.cfg.camera.distortion_k1_k2_p1_p2_k3, float)
    roi = T["sensor_msgs/msg/RegionOfInterest"](0, 0, 0, 0, False)
    P = np.c_[Kmat, np.zeros(3)]
    if k == 1 and plan.cfg.camera.stereo_baseline_m > 0.0:  # the right camera of a rectified
        P[0, 3] = -K.fx * plan.cfg.camera.stereo_baseline_m  # pair: Tx = -fx B (ROS's rule)
    yield t_ns, f"/cam{k}/camera_info", T[INFO](
        _header(t_ns, name), K.height_px, K.width_px, "plumb_bob", dist, Kmat.ravel(),
        np.eye(3).ravel(), P.ravel(), 0, 0, roi,
    )  # fmt: skip
    p = plan.preset
    seg, inst, normal, flow = paths.pass_files(t_ns)
    if p.segmentation:
        for path, suffix, enc, dtype in ((seg, "segmentation", "mono8", "<u1"),
                                         (inst, "instances", "mono16", "<u2")):  # fmt: skip
            ids = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
            if ids is None:
                raise InputError(f"{path}: missing or unreadable segmentation")
            yield t_ns, f"/cam{k}/{suffix}", _image(t_ns, ids.astype(dtype), enc, name)
    if p.normals:
        ch = read_exr_channels(normal)
        n_C = np.stack([ch[a] for a in "XYZ"], -1).astype("<f4")
        yield t_ns, f"/cam{k}/normals", _image(t_ns, n_C, "32FC3", name)
    if p.flow:
        ch = read_exr_channels(flow)
        keys = ("forward_dx", "forward_dy", "backward_dx", "backward_dy")
        f4 = np.stack([ch[key] for key in keys], -1).astype("<f4")
        yield t_ns, f"/cam{k}/flow", _image(t_ns, f4, "32FC4", name)


MILLIGAUSS_T = 1e-7


def world_to_geodetic(
    p_W: FloatArray, origin_lat_lon_alt: tuple[float, float, float]
) -> FloatArray:
    """(N, 3) latitude [deg], longitude [deg], altitude [m] of world points ``p_W`` (N, 3) [m]
    (x north, y west, z up) about the origin (latitude [deg], longitude [deg], altitude [m])."""
    lat0, lon0, alt0 = origin_lat_lon_alt
    phi = np.radians(lat0)
    w = 1.0 - WGS84_E2 * np.sin(phi) ** 2
    r_n = WGS84_A_M * (1.0 - WGS84_E2) / w**1.5  # meridian radius of curvature
    r_e = WGS84_A_M / np.sqrt(w)  # prime vertical
    p = np.asarray(p_W, float).reshape(-1, 3)
    lat = lat0 + np.degrees(p[:, 0] / r_n)
    lon = lon0 - np.degrees(p[:, 1] / (r_e * np.cos(phi)))
    return np.c_[lat, lon, alt0 + p[:, 2]]


def _header(t_ns: int, frame_id: str) -> Any:
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    return T["std_msgs/msg/Header"](T["builtin_interfaces/msg/Time"](sec, nsec), frame_id)


def _vec(v: FloatArray) -> Any:
    return T["geometry_msgs/msg/Vector3"](float(v[0]), float(v[1]), float(v[2]))


def _diag(var: float) -> np.ndarray:
    return np.diag([var] * 3).ravel().astype(np.float64)


def _messages(
    plan: RenderPlan, origin: tuple[float, float, float]
) -> Iterator[tuple[int, str, Any]]:
    """Every message of the bag as (timestamp [ns], topic, message), per topic in time order."""
    cfg: Config = plan.cfg
    paths = plan.paths
    s = cfg.sensors
    rig = paths.rig(rig_size(cfg.camera))
    for f in plan.frames:
        for cam in rig:
            yield from _camera_messages(plan, cam, f.timestamp_ns)
    t, imu = rundir.read_csv(paths.imu, 6)
    no_orientation = np.r_[-1.0, np.zeros(8)]
    q0 = T["geometry_msgs/msg/Quaternion"](0.0, 0.0, 0.0, 1.0)
    for tk, row in zip(t, imu):
        yield int(tk), IMU_TOPIC, T["sensor_msgs/msg/Imu"](
            _header(int(tk), "imu0"), q0, no_orientation, _vec(row[0:3]),
            _diag(s.gyro.noise_std**2), _vec(row[3:6]), _diag(s.accel.noise_std**2),
        )  # fmt: skip
    t, mag = rundir.read_csv(paths.mag, 3)
    for tk, row in zip(t, mag):
        yield int(tk), MAG_TOPIC, T["sensor_msgs/msg/MagneticField"](
            _header(int(tk), "imu0"), _vec(row * MILLIGAUSS_T),
            _diag((s.mag.noise_std * MILLIGAUSS_T) ** 2),
        )  # fmt: skip
    t, gps = rundir.read_csv(paths.gps, 6)
    geo = world_to_geodetic(gps[:, 0:3], origin)
    status = T["sensor_msgs/msg/NavSatStatus"](0, 1)  # STATUS_FIX, SERVICE_GPS
    for tk, (lat, lon, alt) in zip(t, geo):
        yield int(tk), GPS_TOPIC, T["sensor_msgs/msg/NavSatFix"](
            _header(int(tk), "gps0"), status, float(lat), float(lon), float(alt),
            _diag(s.gps.position_std_m**2), 2,  # COVARIANCE_TYPE_DIAGONAL_KNOWN
        )  # fmt: skip
    gt = rundir.read_groundtruth(paths)
    for tk, p, q in zip(gt.timestamps_ns, gt.p_W, gt.q_WB):
        pose = T["geometry_msgs/msg/Pose"](
            T["geometry_msgs/msg/Point"](*map(float, p)),
            T["geometry_msgs/msg/Quaternion"](float(q[1]), float(q[2]), float(q[3]), float(q[0])),
        )
        yield int(tk), GT_TOPIC, T["geometry_msgs/msg/PoseStamped"](_header(int(tk), "world"), pose)


def write_rosbag(plan: RenderPlan, out: Path, origin: tuple[float, float, float]) -> dict[str, int]:
    """Write the ROS 2 bag of the rendered run of ``plan`` into the new directory ``out``.

    Messages go in time order (ties in :func:`bag_topics` order). ``out`` must not exist (rosbags
    refuses to overwrite): :func:`write_rosbag_atomic` writes one in place of another.
    Returns the message count per topic.
    """
    topics = bag_topics(plan)
    order = {topic: i for i, topic in enumerate(topics)}
    messages = sorted(_messages(plan, origin), key=lambda m: (m[0], order[m[1]]))
    counts = dict.fromkeys(topics, 0)
    with Writer(out, version=8) as writer:
        conns = {topic: writer.add_connection(topic, kind, typestore=TYPESTORE)
                 for topic, kind in topics.items()}  # fmt: skip
        for t_ns, topic, msg in messages:
            writer.write(conns[topic], t_ns, TYPESTORE.serialize_cdr(msg, topics[topic]))
            counts[topic] += 1
    return counts


def write_rosbag_atomic(
    plan: RenderPlan, final: Path, origin: tuple[float, float, float]
) -> dict[str, int]:
    """Write the ROS 2 bag of ``plan`` onto the directory ``final``, replacing any bag there.

    The bag is written as ``<tmp>/<final's name>`` in a temporary directory beside ``final``
    (rosbags names its database after the bag's directory, so the bytes are those of a bag
    written at ``final``), then moved onto ``final`` by :func:`swap_directory`: a kill leaves
    the old bag or the new one under ``final``, never a part of one. Returns the message count
    per topic.
    """
    final = Path(final)
    tmp = temporary_dir_beside(final)
    try:
        counts = write_rosbag(plan, tmp / final.name, origin)
        swap_directory(tmp / final.name, final)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return counts
