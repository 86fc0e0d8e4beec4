"""The run directory: an EuRoC/ASL-style dataset, written atomically, read strictly.

Layout (README "Run directory"): ``config.yaml`` plus ``mav0/<sensor>/data.csv`` files whose
first column is an integer timestamp in nanoseconds since the start of the flight.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml

from pipeline.configio import parse_yaml
from pipeline.errors import InputError
from pipeline.estimators.common import GroundTruth
from pipeline.files.atomic import write_text_atomic
from pipeline.geometry import FloatArray
from pipeline.passes import PASSES
from pipeline.timestamps import check_timestamps

GROUNDTRUTH_HEADER = (
    "#timestamp [ns]",
    "p_RS_R_x [m]", "p_RS_R_y [m]", "p_RS_R_z [m]",
    "q_RS_w []", "q_RS_x []", "q_RS_y []", "q_RS_z []",
    "v_RS_R_x [m s^-1]", "v_RS_R_y [m s^-1]", "v_RS_R_z [m s^-1]",
    "b_w_RS_S_x [rad s^-1]", "b_w_RS_S_y [rad s^-1]", "b_w_RS_S_z [rad s^-1]",
    "b_a_RS_S_x [m s^-2]", "b_a_RS_S_y [m s^-2]", "b_a_RS_S_z [m s^-2]",
)  # fmt: skip
IMU_HEADER = (
    "#timestamp [ns]",
    "w_RS_S_x [rad s^-1]", "w_RS_S_y [rad s^-1]", "w_RS_S_z [rad s^-1]",
    "a_RS_S_x [m s^-2]", "a_RS_S_y [m s^-2]", "a_RS_S_z [m s^-2]",
)  # fmt: skip
MAG_HEADER = ("#timestamp [ns]", "m_S_x [mG]", "m_S_y [mG]", "m_S_z [mG]")
GPS_HEADER = (
    "#timestamp [ns]",
    "p_W_x [m]", "p_W_y [m]", "p_W_z [m]",
    "v_W_x [m s^-1]", "v_W_y [m s^-1]", "v_W_z [m s^-1]",
)  # fmt: skip
TRUTH_HEADER = (
    "#timestamp [ns]",
    "omega_B_x [rad s^-1]", "omega_B_y [rad s^-1]", "omega_B_z [rad s^-1]",
    "a_W_x [m s^-2]", "a_W_y [m s^-2]", "a_W_z [m s^-2]",
    "u_1 [N]", "u_2 [N]", "u_3 [N]", "u_4 [N]",
    "b_m_S_x [mG]", "b_m_S_y [mG]", "b_m_S_z [mG]",
    "wind_W_x [m s^-1]", "wind_W_y [m s^-1]", "wind_W_z [m s^-1]",
    "u_cmd_1 [N]", "u_cmd_2 [N]", "u_cmd_3 [N]", "u_cmd_4 [N]",
)  # fmt: skip
#: the onboard filter's estimate (``controller.feedback: estimate``), ``mav0/onboard0``
ONBOARD_HEADER = (
    "#timestamp [ns]",
    "p_W_x [m]", "p_W_y [m]", "p_W_z [m]",
    "q_WB_w []", "q_WB_x []", "q_WB_y []", "q_WB_z []",
    "v_W_x [m s^-1]", "v_W_y [m s^-1]", "v_W_z [m s^-1]",
    "b_g_x [rad s^-1]", "b_g_y [rad s^-1]", "b_g_z [rad s^-1]",
    "b_a_x [m s^-2]", "b_a_y [m s^-2]", "b_a_z [m s^-2]",
    "b_m_x [mG]", "b_m_y [mG]", "b_m_z [mG]",
    "std_p_x [m]", "std_p_y [m]", "std_p_z [m]",
    "std_v_x [m s^-1]", "std_v_y [m s^-1]", "std_v_z [m s^-1]",
    "std_theta_x [rad]", "std_theta_y [rad]", "std_theta_z [rad]",
)  # fmt: skip
CAM_HEADER = ("#timestamp [ns]", "filename")


@dataclass(frozen=True)
class RunPaths:
    """Paths inside one run directory; the camera's (``camN``, ``depthN``, ``segN``, ...) of
    camera ``camera`` of the rig (0: the downward cam0 everything is estimated from)."""

    root: Path
    camera: int = 0

    def for_camera(self, camera: int) -> RunPaths:
        """The same run's paths for camera ``camera`` of the rig."""
        return RunPaths(self.root, camera)

    def rig(self, n_cameras: int) -> list[RunPaths]:
        """The paths of each of the rig's ``n_cameras`` cameras, cam0 first."""
        return [RunPaths(self.root, k) for k in range(n_cameras)]

    @property
    def config(self) -> Path:
        return self.root / "config.yaml"

    @property
    def mav0(self) -> Path:
        return self.root / "mav0"

    @property
    def groundtruth(self) -> Path:
        return self.mav0 / "state_groundtruth_estimate0" / "data.csv"

    @property
    def truth_extra(self) -> Path:
        """Extra ground truth: body rates, inertial acceleration, motor forces, mag bias."""
        return self.mav0 / "truth0" / "data.csv"

    @property
    def onboard(self) -> Path:
        """The onboard filter's estimate (``controller.feedback: estimate`` only)."""
        return self.mav0 / "onboard0" / "data.csv"

    @property
    def onboard_sensor(self) -> Path:
        """The onboard filter's start: its initial covariance."""
        return self.mav0 / "onboard0" / "sensor.yaml"

    @property
    def imu(self) -> Path:
        return self.mav0 / "imu0" / "data.csv"

    @property
    def imu_sensor(self) -> Path:
        return self.mav0 / "imu0" / "sensor.yaml"

    @property
    def mag(self) -> Path:
        return self.mav0 / "mag0" / "data.csv"

    @property
    def gps(self) -> Path:
        return self.mav0 / "gps0" / "data.csv"

    @property
    def cam(self) -> Path:
        return self.mav0 / f"cam{self.camera}" / "data.csv"

    @property
    def cam_sensor(self) -> Path:
        return self.mav0 / f"cam{self.camera}" / "sensor.yaml"

    @property
    def cam_frames(self) -> Path:
        return self.mav0 / f"cam{self.camera}" / "data"

    @property
    def depth_frames(self) -> Path:
        return self.mav0 / f"depth{self.camera}" / "data"

    @property
    def render_log(self) -> Path:
        """Per-frame render metadata (render time, samples, seed)."""
        return self.mav0 / f"cam{self.camera}" / "render.csv"

    def frame(self, timestamp_ns: int) -> Path:
        return self.cam_frames / f"{timestamp_ns}.png"

    def depth(self, timestamp_ns: int) -> Path:
        return self.depth_frames / f"{timestamp_ns}.exr"

    @property
    def seg_frames(self) -> Path:
        """Class segmentation (8-bit PNG, ids of :data:`pipeline.passes.CLASSES`)."""
        return self.mav0 / f"seg{self.camera}" / "data"

    @property
    def inst_frames(self) -> Path:
        """Instance segmentation (16-bit PNG, ids in ``inst0/sensor.yaml``)."""
        return self.mav0 / f"inst{self.camera}" / "data"

    @property
    def normal_frames(self) -> Path:
        """Unit normals in the camera frame (EXR X, Y, Z)."""
        return self.mav0 / f"normal{self.camera}" / "data"

    @property
    def flow_frames(self) -> Path:
        """The motion field to the previous and the next frame [px] (EXR)."""
        return self.mav0 / f"flow{self.camera}" / "data"

    @property
    def pass_folders(self) -> tuple[Path, ...]:
        """The ground-truth passes' frame folders (:mod:`pipeline.passes`)."""
        return tuple(self.mav0 / f"{stem}{self.camera}" / "data" for stem, _, _ in PASSES)

    @property
    def pass_records(self) -> tuple[Path, ...]:
        """The ground-truth passes' ``sensor.yaml`` (present for the passes a preset writes)."""
        return tuple(folder.parent / "sensor.yaml" for folder in self.pass_folders)

    def pass_files(self, timestamp_ns: int) -> tuple[Path, ...]:
        """One frame's ground-truth pass files, in :attr:`pass_folders` order."""
        t = int(timestamp_ns)
        return (self.seg_frames / f"{t}.png", self.inst_frames / f"{t}.png",
                self.normal_frames / f"{t}.exr", self.flow_frames / f"{t}.exr")  # fmt: skip

    @property
    def linear_frames(self) -> Path:
        """Linear radiance of every frame (``imaging.enabled``): RGB float32 EXRs."""
        return self.mav0 / f"cam{self.camera}" / "linear"

    def linear(self, timestamp_ns: int) -> Path:
        return self.linear_frames / f"{timestamp_ns}.exr"

    @property
    def develop_record(self) -> Path:
        """What ``develop`` applied to the linear frames (imaging config, frame hashes)."""
        return self.mav0 / f"cam{self.camera}" / "develop.yaml"


# ---------------------------------------------------------------------------------------------
# Writing (atomically, through pipeline.files.atomic)


def format_rows(header: Sequence[str], timestamps_ns: np.ndarray, values: np.ndarray) -> str:
    """CSV text: header line, then ``timestamp,v1,v2,...`` with round-trip float precision."""
    values = np.asarray(values, dtype=np.float64).reshape(len(timestamps_ns), -1)
    lines = [",".join(header)]
    for t, row in zip(np.asarray(timestamps_ns, dtype=np.int64), values):
        lines.append(str(int(t)) + "," + ",".join(repr(float(v)) for v in row))
    return "\n".join(lines) + "\n"


def write_csv_atomic(
    path: Path, header: Sequence[str], timestamps_ns: np.ndarray, values: np.ndarray
) -> None:
    """Write a EuRoC CSV (integer ns timestamp + float columns) atomically."""
    write_text_atomic(path, format_rows(header, timestamps_ns, values))


# ---------------------------------------------------------------------------------------------
# Reading


def read_text(path: Path) -> str:
    """The text of ``path`` (InputError naming it if missing, unreadable or not UTF-8 text)."""
    path = Path(path)
    try:
        return path.read_text()
    except FileNotFoundError:
        raise InputError(f"{path}: file not found") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text file (binary or corrupt)") from None
    except OSError as e:
        raise InputError(f"{path}: cannot read: {e.strerror}") from None


def read_record(path: Path, *, strict: bool = False, what: str = "record") -> dict[str, Any] | None:
    """The mapping in a small YAML record file (a stamp, a cached result) if there is one.

    Parameters
    ----------
    path : Path
        The record, e.g. ``sweep-setting.yaml``, ``mav0/cam0/render.yaml``.
    strict : bool
        What a corrupt record is: ``False`` (a cache the caller recomputes) gives ``None``;
        ``True`` (a record the caller must trust, as the one of a partly rendered run) raises
        InputError.
    what : str
        The record's name in the strict error, ``"<path>: malformed <what>"``.

    Returns
    -------
    dict or None
        ``None`` when ``path`` is missing (no file there); the mapping when it holds one
        (``{}`` when empty); ``None`` when it is corrupt and not ``strict``. Corrupt: unreadable,
        not UTF-8 text, not YAML, or YAML whose top level is not a mapping.

    Raises
    ------
    InputError
        With ``strict``, a corrupt record: one line naming it (as :func:`read_text` for an
        unreadable or binary file, else ``malformed <what>``).
    """
    path = Path(path)
    if not path.is_file():
        return None
    mapping: dict[str, Any] | None = None  # corrupt until parsed into a mapping
    try:
        data = yaml.safe_load(read_text(path))
        mapping = {} if data is None else data if isinstance(data, dict) else None
    except InputError:  # unreadable or binary: read_text's line
        if strict:
            raise
        return None
    except yaml.YAMLError:
        pass
    if mapping is None and strict:
        raise InputError(f"{path}: malformed {what}")
    return mapping


def read_csv(path: Path, n_values: int) -> tuple[np.ndarray, FloatArray]:
    """Read a EuRoC CSV with ``n_values`` float columns after the timestamp.

    Returns
    -------
    timestamps_ns : (N,) int64
    values : (N, n_values) float64

    Raises
    ------
    InputError
        If the file is missing, malformed, or its timestamps are not strictly increasing.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: file not found")
    lines = [(i, ln) for i, ln in enumerate(read_text(path).splitlines(), start=1)
             if ln.strip() and not ln.startswith("#")]  # fmt: skip
    for i, ln in lines:
        if ln.count(",") != n_values:
            raise InputError(
                f"{path}: line {i} has {ln.count(',') + 1} columns, expected {n_values + 1}"
            )
    try:
        raw = np.array([ln.split(",") for _, ln in lines], dtype=str).reshape(-1, n_values + 1)
    except ValueError as e:
        raise InputError(f"{path}: malformed CSV ({e})") from None
    if raw.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros((0, n_values))
    if raw.shape[1] != n_values + 1:
        raise InputError(f"{path}: expected {n_values + 1} columns, found {raw.shape[1]}")
    try:
        t = raw[:, 0].astype(np.int64)
        v = raw[:, 1:].astype(np.float64)
    except ValueError:
        raise InputError(f"{path}: non-numeric value") from None
    bad = ~np.all(np.isfinite(v), axis=1)
    if np.any(bad):
        raise InputError(f"{path}: non-finite value (NaN or inf) at timestamp {t[np.argmax(bad)]}")
    check_timestamps(t, path)
    return t, v


def read_cam_index(path: Path) -> tuple[np.ndarray, list[str]]:
    """Read ``cam0/data.csv``: (timestamps [ns], filenames)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: file not found")
    ts: list[int] = []
    names: list[str] = []
    for n, line in enumerate(read_text(path).splitlines(), start=1):
        if not line.strip() or line.startswith("#"):
            continue
        parts = line.split(",")
        if len(parts) != 2:
            raise InputError(f"{path}: line {n}: expected 'timestamp,filename'")
        try:
            ts.append(int(parts[0]))
        except ValueError:
            raise InputError(f"{path}: line {n}: bad timestamp {parts[0]!r}") from None
        names.append(parts[1].strip())
    t = np.asarray(ts, dtype=np.int64)
    check_timestamps(t, path)
    return t, names


def format_cam_index(timestamps_ns: np.ndarray) -> str:
    """The text of ``cam0/data.csv`` listing ``<ns>.png`` for every timestamp."""
    lines = [",".join(CAM_HEADER)] + [f"{int(t)},{int(t)}.png" for t in timestamps_ns]
    return "\n".join(lines) + "\n"


def write_cam_index(path: Path, timestamps_ns: np.ndarray) -> None:
    """Write ``cam0/data.csv`` (:func:`format_cam_index`) atomically."""
    write_text_atomic(path, format_cam_index(timestamps_ns))


def read_groundtruth(paths: RunPaths) -> GroundTruth:
    """Read the run's ground truth (InputError if missing or malformed)."""
    t, v = read_csv(paths.groundtruth, len(GROUNDTRUTH_HEADER) - 1)
    if len(t) == 0:
        raise InputError(f"{paths.groundtruth}: no ground-truth rows")
    return GroundTruth(t, v[:, 0:3], v[:, 3:7], v[:, 7:10], v[:, 10:13], v[:, 13:16])


def read_run_config(paths: RunPaths) -> dict[str, Any]:
    """The resolved config stored with a run (InputError if missing)."""
    if not paths.config.is_file():
        raise InputError(f"{paths.root}: not a run directory (no config.yaml)")
    try:
        data = parse_yaml(read_text(paths.config))
    except yaml.YAMLError:
        raise InputError(f"{paths.config}: malformed run config (invalid YAML)") from None
    if not isinstance(data, dict) or "config" not in data:
        raise InputError(f"{paths.config}: malformed run config")
    return data


def frames_present(paths: RunPaths) -> bool:
    """Whether the run has rendered frames (``mav0/cam0/data/*.png``)."""
    return paths.cam_frames.is_dir() and any(paths.cam_frames.glob("*.png"))


def frames_complete(paths: RunPaths) -> bool:
    """Every timestamp of ``cam0/data.csv`` has its PNG, in cam0 and in every further camera of
    the rig (each ``camN/data.csv`` the renderer wrote before it rendered anything)."""
    if not frames_present(paths):
        return False
    _, names = read_cam_index(paths.cam)
    cam = paths.for_camera(0)
    while cam.cam.is_file():
        if not all((cam.cam_frames / n).is_file() for n in names):
            return False
        cam = cam.for_camera(cam.camera + 1)
    return True


def frame_size(paths: RunPaths) -> tuple[int, int] | None:
    """(width, height) [px] of the run's frames: ``cam0/sensor.yaml``, else the first PNG."""
    if paths.cam_sensor.is_file():
        try:
            w, h = yaml.safe_load(paths.cam_sensor.read_text())["resolution"]
            return int(w), int(h)
        except (yaml.YAMLError, KeyError, TypeError, ValueError):
            pass
    files = sorted(paths.cam_frames.glob("*.png")) if paths.cam_frames.is_dir() else []
    img = cv2.imread(str(files[0]), cv2.IMREAD_GRAYSCALE) if files else None
    return None if img is None else (int(img.shape[1]), int(img.shape[0]))
