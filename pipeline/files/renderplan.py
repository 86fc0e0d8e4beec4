"""What the renderer must do for a run, as plain data (no Blender here).

``plan_render`` reads and checks a run directory (config, ground truth, frame timestamps, the
preset, earlier partial renders) and returns a :class:`RenderPlan`: per frame the OpenCV camera
pose ``T_W_C``, the Cycles seed and the output paths. ``blender.render`` only applies it. Every
check happens here, before anything is written, so bad input leaves the run untouched.

Files written beside the frames:

- ``mav0/cam0/sensor.yaml``: EuRoC/Kalibr camera description (intrinsics ``[fu, fv, cu, cv]`` in
  OpenCV pixel convention, zero distortion, resolution, rate, ``T_BS`` = camera → body).
- ``mav0/cam0/render.yaml``: the preset (``preset_name`` and the settings, ``preset``), the
  Cycles seed, the scene's build record. A run partly rendered with another preset is refused;
  a record written before the name's key was renamed (``quality``) reads as ``preset_name``.
- ``mav0/cam0/render.csv``: one row per finished frame (render time, samples, seed, RSS).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Collection
from dataclasses import MISSING, dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.camera import Intrinsics, intrinsics, rig_T_B_C
from pipeline.config import Config, RenderPreset, with_renamed_keys
from pipeline.configio import to_plain
from pipeline.dynamics import ROTOR_SPIN, rotor_speeds_rad_s
from pipeline.errors import InputError
from pipeline.files import rundir
from pipeline.files.runconfig import RunBlock, resolve_config, write_run_config
from pipeline.files.world import SCRIPT_KEY, world_mismatch
from pipeline.geometry import FloatArray, interpolate_pose, quat_to_rotmat, transform
from pipeline.imaging import auto_exposure_time_s
from pipeline.vision.ideal import scene_radiance

RENDER_LOG_HEADER = (
    "#timestamp [ns]", "render_time [s]", "samples []", "cycles_seed []", "threads []", "rss [MiB]",
)  # fmt: skip


@dataclass(frozen=True)
class FramePlan:
    """One frame to render."""

    timestamp_ns: int
    T_W_C: FloatArray  # (4, 4) OpenCV camera pose at the timestamp
    # camera poses across the blur window (offset from the frame's centre [s], T_W_C), every
    # ≤ 1 ms: the flight's own motion during the exposure and read-out; () without blur
    exposure_keys: tuple[tuple[float, FloatArray], ...]
    cycles_seed: int
    png: Path
    exr: Path | None  # None when the preset writes no depth
    linear: Path | None = None  # linear radiance EXR (imaging.enabled), for the sensor model
    # the vehicle (airframe.enabled, a flown run): across the blur window (or at its centre
    # without blur) the offset [s], the body pose T_W_B and the four rotor angles about +z_B
    # [rad]; () where no vehicle is drawn
    vehicle_keys: tuple[tuple[float, FloatArray, FloatArray], ...] = ()


@dataclass(frozen=True)
class RenderPlan:
    """Everything ``blender.render`` needs for one run."""

    paths: rundir.RunPaths
    cfg: Config
    preset_name: str
    preset: RenderPreset
    intrinsics: Intrinsics
    cycles_seed: int  # the run's seed for Cycles (``run.cycles_seed`` of config.yaml)
    threads: int
    dt_s: float  # system step: one Blender frame
    blur_window_s: float  # the window the keys span: exposure (motion blur) + rolling read-out [s]
    row_exposure_fraction: float  # each row's exposure as a fraction of the window (1: global)
    frames: tuple[FramePlan, ...]  # every frame of the run (or those asked), in timestamp order
    done: dict[int, str]  # timestamp -> its render.csv row, for frames already complete
    record: dict[str, Any]  # the content of render.yaml
    timestamps_ns: tuple[int, ...]  # every frame of the run (cam0's index), in order

    @property
    def todo(self) -> list[FramePlan]:
        """Frames still to render."""
        return [f for f in self.frames if f.timestamp_ns not in self.done]


def frame_seed(cycles_seed: int, timestamp_ns: int, camera: int = 0) -> int:
    """Cycles seed of one frame: a function of the run's seed, the timestamp and the camera of
    the rig only (cam0's as before there were more).

    Frames get independent noise, and a resumed render gives every frame the seed an
    uninterrupted one would have.
    """
    key = [int(cycles_seed), int(timestamp_ns)] + ([int(camera)] if camera else [])
    state = np.random.SeedSequence(key).generate_state(1)
    return int(state[0] % (2**31 - 1))


def resolve_threads(threads: int | None) -> int:
    """Explicit Cycles thread count (``None`` or 0: every CPU this process may use)."""
    if threads:
        return int(threads)
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def camera_sensor_yaml(cfg: Config, K: Intrinsics, camera: int = 0) -> dict[str, Any]:
    """EuRoC/Kalibr ``camN/sensor.yaml`` of camera ``camera`` of the rig: pinhole intrinsics,
    the lens distortion, ``T_BS`` (the camera as mounted, the frames' ground truth) and
    ``T_BS_nominal`` (what the estimators use)."""
    T_BS = rig_T_B_C(cfg.camera)[camera]
    T_nominal = rig_T_B_C(cfg.camera, mounted=False)[camera]
    return {
        "timeshift_cam_imu": cfg.camera.time_offset_ms * 1e-3,  # [s] t_imu = t_cam + shift
        "shutter": "rolling" if cfg.camera.readout_ms > 0 else "global",
        "line_delay_s": cfg.camera.readout_ms * 1e-3 / K.height_px,  # row k read k × this later
        "T_BS_nominal": {
            "cols": 4,
            "rows": 4,
            "data": [float(v) for v in T_nominal.ravel()],
        },
        "sensor_type": "camera",
        "comment": "rendered with Blender Cycles; intrinsics in OpenCV pixel convention "
        "(centre of the top-left pixel is (0, 0)); T_BS maps camera (OpenCV) to body",
        "T_BS": {"cols": 4, "rows": 4, "data": [float(v) for v in T_BS.ravel()]},
        "rate_hz": cfg.sim.rate_hz / cfg.sim.camera_every_n_steps,
        "resolution": [K.width_px, K.height_px],
        "camera_model": "pinhole",
        "intrinsics": [K.fx, K.fy, K.cx, K.cy],
        "distortion_model": "radial-tangential",  # EuRoC's k1 k2 p1 p2, and OpenCV's k3
        "distortion_coefficients": [float(v) for v in cfg.camera.distortion_k1_k2_p1_p2_k3[:4]],
        "distortion_k3": float(cfg.camera.distortion_k1_k2_p1_p2_k3[4]),
    }


def read_render_log(path: Path) -> dict[int, str]:
    """Rows of ``render.csv`` by timestamp (empty if absent; a torn last line is dropped)."""
    if not path.is_file():
        return {}
    rows: dict[int, str] = {}
    for line in rundir.read_text(path).splitlines():
        if not line or line.startswith("#"):
            continue
        parts = line.split(",")
        if len(parts) != len(RENDER_LOG_HEADER):
            continue
        try:
            rows[int(parts[0])] = line
        except ValueError:
            continue
    return rows


def format_render_log(rows: dict[int, str]) -> str:
    """``render.csv`` text with the rows in timestamp order."""
    return "\n".join([",".join(RENDER_LOG_HEADER)] + [rows[t] for t in sorted(rows)]) + "\n"


def write_pose_run(
    run_dir: Path, cfg: Config, p_W: FloatArray, q_WB: FloatArray, *, cycles_seed: int,
    name: str = "poses", v_W: FloatArray | None = None,
) -> rundir.RunPaths:  # fmt: skip
    """Write a minimal run directory that renders one frame per given body pose.

    The frames get timestamps ``k * cfg.sim.dt_ns``; velocities are ``v_W`` (N, 3) [m/s] or
    zero (what the exposure's sub-step poses are interpolated with), biases zero. This is
    what stages that need renders of arbitrary poses (e.g. calibration) hand to
    ``python -m blender.render --run DIR``: only ``config.yaml``, the ground truth and
    ``cam0/data.csv`` are written.

    Parameters
    ----------
    run_dir : Path
        Directory to create (files inside are replaced).
    cfg : Config
        Resolved config (camera, board, world, presets).
    p_W : (N, 3) array
        Body positions in the world frame [m].
    q_WB : (N, 4) array
        Body attitudes, wxyz.
    cycles_seed : int
        Cycles seed of the run (``run.cycles_seed``).
    name : str
        Recorded as ``run.trajectory``.
    """
    p = np.asarray(p_W, dtype=np.float64).reshape(-1, 3)
    q = np.asarray(q_WB, dtype=np.float64).reshape(-1, 4)
    if len(p) != len(q) or len(p) == 0:
        raise ValueError("p_W and q_WB must hold the same, non-zero number of poses")
    paths = rundir.RunPaths(Path(run_dir))
    t_ns = np.arange(len(p), dtype=np.int64) * cfg.sim.dt_ns
    v = np.zeros((len(p), 3)) if v_W is None else np.asarray(v_W, dtype=np.float64).reshape(-1, 3)
    gt = np.hstack([p, q, v, np.zeros((len(p), 6))])
    rundir.write_csv_atomic(paths.groundtruth, rundir.GROUNDTRUTH_HEADER, t_ns, gt)
    rundir.write_cam_index(paths.cam, t_ns)
    block = RunBlock(name, int(t_ns[-1]) / 1e9, cfg.seed, len(p), len(p), int(cycles_seed))
    write_run_config(paths, block, cfg)
    return paths


def render_preset(cfg: Config, preset_name: str | None = None) -> tuple[str, RenderPreset]:
    """The name and settings of the preset a run renders with (default ``render.preset``), its
    ``shutter_s`` the camera's own choice under ``imaging.exposure_time: auto``.

    Raises
    ------
    ConfigError
        Unknown preset.
    """
    name = cfg.render.preset if preset_name is None else preset_name
    preset = cfg.preset(name)
    if cfg.imaging.enabled and cfg.imaging.exposure_time == "auto":  # the camera's own time
        white = scene_radiance(cfg.board, cfg.world)[1]
        preset = replace(preset, shutter_s=auto_exposure_time_s(cfg.imaging, white))
    return name, preset


def blur_window_s(cfg: Config, preset: RenderPreset) -> tuple[float, float]:
    """(exposure, rolling read-out) [s] a frame's keys span: the exposure only where the preset
    blurs."""
    return (preset.shutter_s if preset.motion_blur else 0.0), cfg.camera.readout_ms * 1e-3


def exposure_end_s(cfg: Config, preset: RenderPreset) -> float:
    """How long after its stamp a frame's last key is [s]: the camera's time offset plus half
    its blur window (what a frame rendered as the flight goes needs of it)."""
    offset_ns = int(round(cfg.camera.time_offset_ms * 1e6))
    half_ns = int(round(0.5 * sum(blur_window_s(cfg, preset)) * 1e9))
    return (offset_ns + half_ns) * 1e-9


def plan_render(
    run_dir: Path,
    preset_name: str | None = None,
    *,
    threads: int | None = None,
    camera: int = 0,
    only: Collection[int] | None = None,
) -> RenderPlan:
    """Check run directory ``run_dir`` and plan the render of camera ``camera`` of its rig
    (:func:`pipeline.camera.rig_T_B_C`; cam0's frame timestamps) with preset ``preset_name``.

    ``only``: plan just these frames (the render server asked for one frame of a growing
    flight: the poses of the others are not computed); ignored with the ``flow`` pass, whose
    frames need their neighbours'. The plan's frames are the bytes of the whole run's.

    Parameters
    ----------
    run_dir : Path
        A run with ``config.yaml``, ``mav0/state_groundtruth_estimate0/data.csv`` and
        ``mav0/cam0/data.csv`` (other sensors are not needed).
    preset_name : str, optional
        Preset name; default ``render.preset`` of the run's config.
    threads : int, optional
        Cycles threads (default or 0: every usable CPU).

    Raises
    ------
    InputError
        Missing or malformed run files, a frame timestamp absent from the ground truth, or a run
        partly rendered with another preset.
    ConfigError
        Unknown preset.
    """
    paths = rundir.RunPaths(Path(run_dir), camera)
    resolved = resolve_config(run_dir=paths.root)
    cfg = resolved.cfg
    rig = rig_T_B_C(cfg.camera)  # the cameras as mounted render the frames
    if not 0 <= camera < len(rig):
        raise InputError(f"{paths.config}: the rig has no camera {camera} ({len(rig)} cameras)")
    try:
        run_seed = int(resolved.run["cycles_seed"])
    except (KeyError, TypeError, ValueError):
        raise InputError(f"{paths.config}: run.cycles_seed is missing") from None
    name, preset = render_preset(cfg, preset_name)
    K = intrinsics(cfg.camera, preset.width_px, preset.height_px)  # aspect: Config.validate

    gt = rundir.read_groundtruth(paths)
    cam0 = paths.for_camera(0).cam  # every camera of the rig is triggered with cam0
    cam_t, names = rundir.read_cam_index(cam0)
    if len(cam_t) == 0:
        raise InputError(f"{cam0}: no frame timestamps")
    index = np.searchsorted(gt.timestamps_ns, cam_t)
    index_c = np.clip(index, 0, len(gt.timestamps_ns) - 1)
    missing = gt.timestamps_ns[index_c] != cam_t
    if np.any(missing):
        t_bad = int(cam_t[np.argmax(missing)])
        raise InputError(f"{cam0}: frame timestamp {t_bad} is not in {paths.groundtruth}")
    for t, n in zip(cam_t, names):
        if n != f"{int(t)}.png":
            raise InputError(f"{cam0}: filename {n!r} of timestamp {int(t)} is not '<ns>.png'")

    T_B_C_ = rig[camera]
    offset_ns = int(round(cfg.camera.time_offset_ms * 1e6))
    exposure_s, readout_s = blur_window_s(cfg, preset)
    window_s = exposure_s + readout_s
    n_keys = max(3, int(np.ceil(window_s / 1e-3)) + 1) if window_s > 0 else 0

    def body(t_ns: int) -> FloatArray:  # the truth interpolated at t (exact at its samples)
        p, q = interpolate_pose(gt.timestamps_ns, gt.p_W, gt.v_W, gt.q_WB, t_ns)
        return transform(quat_to_rotmat(q), p)

    def pose(t_ns: int) -> FloatArray:
        return body(t_ns) @ T_B_C_

    all_t = tuple(int(t) for t in cam_t)
    wanted = None if only is None else {int(t) for t in only}
    if wanted is not None and wanted - set(all_t):
        raise InputError(f"{cam0}: timestamp {min(wanted - set(all_t))} is not a frame of the run")
    if wanted is not None and not preset.flow:
        cam_t = np.array([t for t in all_t if t in wanted], dtype=np.int64)
    centre = [pose(int(t) + offset_ns) for t in cam_t]  # exposed at t + δ
    taus = np.linspace(-0.5 * window_s, 0.5 * window_s, n_keys)
    keys = [
        tuple((float(tau), pose(int(t) + offset_ns + int(round(tau * 1e9)))) for tau in taus)
        for t in cam_t
    ]
    rotors = rotor_angles(paths, cfg) if cfg.airframe.enabled else None

    def vehicle(t: int) -> tuple[tuple[float, FloatArray, FloatArray], ...]:
        if rotors is None:
            return ()
        offsets = [float(tau) for tau in taus] if n_keys else [0.0]
        at = [int(t) + offset_ns + int(round(tau * 1e9)) for tau in offsets]
        return tuple((tau, body(ti), rotors(ti)) for tau, ti in zip(offsets, at))

    frames = tuple(
        FramePlan(
            timestamp_ns=int(t),
            T_W_C=centre[j],
            exposure_keys=keys[j],
            cycles_seed=frame_seed(run_seed, int(t), camera),
            png=paths.frame(int(t)),
            exr=paths.depth(int(t)) if preset.depth else None,
            linear=paths.linear(int(t)) if cfg.imaging.enabled else None,
            vehicle_keys=vehicle(int(t)),
        )
        for j, t in enumerate(cam_t)
    )
    dt_s = (  # one system step (a run of one pose, or a flight's first row: the config's)
        float(np.median(np.diff(gt.timestamps_ns))) * 1e-9 if len(gt.timestamps_ns) > 1
        else cfg.sim.dt_s
    )  # fmt: skip

    record = {
        "preset_name": name,
        "preset": to_plain(preset),
        "cycles_seed": run_seed,
        **({"camera": camera} if camera else {}),
    }
    done = _completed_frames(paths, frames, record)
    row_fraction = exposure_s / window_s if readout_s > 0 else 1.0
    return RenderPlan(
        paths, cfg, name, preset, K, run_seed, resolve_threads(threads), dt_s, window_s,
        row_fraction, frames, done, record, all_t,
    )  # fmt: skip


def rotor_angles(paths: rundir.RunPaths, cfg: Config) -> Callable[[int], FloatArray] | None:
    """The four rotor angles about +z_B [rad] of a flown run as a function of time [ns]: the
    rotor speeds of the recorded motor forces (``truth0``'s u_1..u_4, :func:`rotor_speeds_rad_s`)
    integrated from 0 at the first sample, each with its rotor's spin; ``None`` for a run with
    no recorded forces (render-only poses: no vehicle is drawn).

    Raises
    ------
    InputError
        A malformed ``truth0`` file.
    """
    if not paths.truth_extra.is_file():
        return None
    t_ns, extra = rundir.read_csv(paths.truth_extra, len(rundir.TRUTH_HEADER) - 1)
    u = extra[:, 6:10]  # u_1..u_4 [N]
    w = rotor_speeds_rad_s(cfg.vehicle, u) * np.asarray(ROTOR_SPIN)
    t_s = (t_ns - t_ns[0]) * 1e-9
    theta = np.vstack([np.zeros(4), np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(t_s)[:, None], 0)])

    def at(t: int) -> FloatArray:
        ts = (t - int(t_ns[0])) * 1e-9
        return np.array([np.interp(ts, t_s, theta[:, i]) for i in range(4)])

    return at


def _with_defaults(preset: Any) -> Any:
    """A recorded preset with the defaults of keys added since it was recorded (a render
    resumes across a code change that only added a key at its default)."""
    if not isinstance(preset, dict):
        return preset
    defaults = {f.name: f.default for f in fields(RenderPreset) if f.default is not MISSING}
    return {**defaults, **preset}


#: keys of render.yaml that were renamed (old → new): a run rendered before resumes
RENAMED_RECORD_KEYS = {"quality": "preset_name"}


def _completed_frames(
    paths: rundir.RunPaths, frames: tuple[FramePlan, ...], record: dict[str, Any]
) -> dict[int, str]:
    """Rows of frames already complete under the same preset (InputError if another one)."""
    log = read_render_log(paths.render_log)
    record_path = paths.render_log.with_name("render.yaml")
    old = rundir.read_record(record_path, strict=True, what="render record")
    if old is not None:
        old = with_renamed_keys(old, RENAMED_RECORD_KEYS)
        same = all(old.get(k) == record[k] for k in ("preset_name", "cycles_seed")) and (
            _with_defaults(old.get("preset")) == record["preset"]  # record: every key
        )
        has_frames = any(f.png.exists() for f in frames)
        if not same and has_frames:
            raise InputError(
                f"{paths.root} is partly rendered with preset {old.get('preset_name')!r} "
                f"(settings in {record_path}); render it with that preset, or delete "
                f"{paths.cam_frames} and {paths.depth_frames.parent} to start over"
            )
        if not same:
            return {}
    elif log:
        raise InputError(f"{paths.render_log} exists without {record_path}: cannot tell its preset")
    return {
        f.timestamp_ns: log[f.timestamp_ns]
        for f in frames
        if f.timestamp_ns in log
        and f.png.is_file()
        and (f.exr is None or f.exr.is_file())
        and (f.linear is None or f.linear.is_file())
    }


def check_scene_record(plan: RenderPlan, scene_record: dict[str, Any]) -> None:
    """InputError unless the world was built for the run: its build record (stored in the
    ``.blend`` by ``blender.scene``) equals the run's :func:`pipeline.files.world.world_inputs`
    (the board and world sections and the builder's hash). The builder's hash is added to the
    plan's ``render.yaml`` record.
    """
    why = world_mismatch(scene_record, plan.cfg)
    if why is not None:
        raise InputError(
            f"the world was built with {why} ({plan.paths.config}): render the run with "
            "`python -m pipeline render` (it builds the run's world), or build a matching world "
            "(`python -m blender.scene --config FILE --out X.blend`) and pass --scene X.blend"
        )
    plan.record["scene"] = {SCRIPT_KEY: scene_record.get(SCRIPT_KEY)}
