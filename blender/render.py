"""Render a run's camera frames with Cycles (CPU): ``python -m blender.render --run DIR``.

One bpy process renders every timestamp of ``mav0/cam0/data.csv`` from the ground-truth pose
(``T_W_C = T_W_B @ T_B_C``) into ``mav0/cam0/data/<ns>.png`` (8-bit sRGB) and
``mav0/depth0/data/<ns>.exr`` (metric depth, channel ``Z``), and writes ``cam0/sensor.yaml``,
``cam0/render.yaml`` and ``cam0/render.csv`` (see :mod:`pipeline.files.renderplan`).

Resumable and atomic: each file is written under a temporary name and renamed; a frame counts as
done once its PNG (and EXR) exist and its row is in ``render.csv``, which is rewritten atomically
after every frame. A rerun skips finished frames and, since every frame's seed depends only on
the run seed and its timestamp, produces the same files as an uninterrupted render.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes.util
import logging
import os
import resource
import shutil
import sys
import tempfile
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import bpy
import numpy as np
import OpenEXR
from mathutils import Matrix, Quaternion, Vector
from tqdm import tqdm

from blender._cli import OneLineParser, native_output_silenced, run_user_errors
from blender.passes import (
    DEPTH_PASS,
    INDEX_PASS,
    NORMAL_PASS,
    assign_instances,
    enable_passes,
    instance_table,
    pass_yamls,
    wants_passes,
    write_passes,
)
from blender.scene import (
    CAMERA_NAME,
    CLOUDS_NAME,
    DEFAULT_SCENE,
    draw_board,
    open_world,
    read_build_record,
    set_sky_light,
)
from blender.vehicle import (
    VEHICLE_NAME,
    build_vehicle,
    motion_steps,
    pose_vehicle,
    remove_vehicle,
)
from pipeline.camera import rig_size
from pipeline.config import CameraConfig, RenderPreset
from pipeline.errors import InputError, OutputError
from pipeline.files import atomic
from pipeline.files.exr import read_exr_channels, write_exr, write_linear_exr
from pipeline.files.renderplan import (
    FramePlan,
    RenderPlan,
    camera_sensor_yaml,
    check_scene_record,
    format_render_log,
    plan_render,
)
from pipeline.files.rundir import write_cam_index
from pipeline.geometry import FloatArray, T_W_Cblender_from_T_W_C
from pipeline.passes import PASSES
from pipeline.supersample import reduce_passes

log = logging.getLogger(__name__)

PIXEL_FILTERS = {"box": "BOX", "gaussian": "GAUSSIAN", "blackman_harris": "BLACKMAN_HARRIS"}
SAMPLING_PATTERNS = {"sobol": "TABULATED_SOBOL", "blue_noise": "BLUE_NOISE"}
COMBINED_PASS = "ViewLayer.Combined"
FRAME_IMAGE = "quadvision frame"  # the image a supersampled frame is saved from


@dataclass(frozen=True)
class RenderResult:
    """What one call of :func:`render_run` did."""

    run_dir: Path
    preset_name: str
    n_frames: int  # frames of the run
    n_rendered: int  # rendered by this call
    n_skipped: int  # already complete
    seconds_per_frame: float  # mean render time of this call's frames (NaN if none)
    device: str  # where Cycles rendered: "CPU" or "<back-end>: <GPU names>"


# ---------------------------------------------------------------------------------------------
# Applying the plan to Blender


def apply_preset(
    scene: bpy.types.Scene, preset: RenderPreset, threads: int, fps: float,
    blur_window_s: float = 0.0, row_exposure_fraction: float = 1.0,
) -> None:  # fmt: skip
    """Set Cycles, film, colour management and output from a render preset.

    ``blur_window_s``: the window the camera's motion-blur keys span (the exposure, the preset's
    ``shutter_s``, plus the rolling read-out) [s]; ``row_exposure_fraction`` < 1: a top-to-bottom
    rolling shutter, each row exposed for that fraction of the window (Cycles' rolling shutter
    duration).
    """
    r, c = scene.render, scene.cycles
    r.engine = "CYCLES"
    c.device = "CPU"
    r.resolution_x, r.resolution_y = preset.width_px, preset.height_px
    r.resolution_percentage = 100 * preset.supersample  # pipeline.supersample brings it back
    r.pixel_aspect_x = r.pixel_aspect_y = 1.0
    r.threads_mode, r.threads = "FIXED", threads
    r.use_persistent_data = True  # keep the BVH between frames: only the camera moves
    r.film_transparent = False
    r.dither_intensity = 0.0  # the 8-bit output is a pure function of the render
    for prop in r.bl_rna.properties:  # no stamp metadata (date, render time) in the files
        if prop.identifier.startswith("use_stamp"):
            setattr(r, prop.identifier, False)
    c.samples = preset.samples
    c.sampling_pattern = SAMPLING_PATTERNS[preset.sampling_pattern]
    c.use_adaptive_sampling = preset.adaptive_threshold > 0.0
    c.adaptive_threshold = preset.adaptive_threshold
    c.adaptive_min_samples = 0
    c.use_denoising = preset.denoiser != "none"
    if c.use_denoising:
        c.denoiser = "OPENIMAGEDENOISE"
        c.denoising_use_gpu = False
        c.denoising_prefilter = preset.denoiser_prefilter.upper()
        c.denoising_quality = preset.denoiser_quality.upper()
    c.pixel_filter_type = PIXEL_FILTERS[preset.pixel_filter]
    c.filter_width = preset.pixel_filter_width_px
    c.max_bounces = preset.max_bounces
    c.diffuse_bounces = c.glossy_bounces = c.transmission_bounces = preset.max_bounces
    c.volume_bounces = 0
    c.use_animated_seed = False
    r.fps, r.fps_base = max(1, round(fps)), max(1, round(fps)) / fps
    r.use_motion_blur = blur_window_s > 0.0
    r.motion_blur_shutter = blur_window_s * fps  # in frames; one frame = one system step
    r.motion_blur_position = "CENTER"
    c.rolling_shutter_type = "TOP" if row_exposure_fraction < 1.0 else "NONE"
    c.rolling_shutter_duration = row_exposure_fraction
    v = scene.view_settings
    scene.display_settings.display_device = "sRGB"
    v.view_transform, v.look = preset.view_transform, "None"
    v.exposure, v.gamma = preset.exposure_ev, 1.0
    for tree in _node_trees():
        for node in tree.nodes:
            if node.type == "TEX_IMAGE":
                node.interpolation = preset.texture_interpolation
    scene.view_layers[0].use_pass_z = preset.depth or preset.supersample > 1
    set_sky_light(scene, preset.sky_light)


#: Cycles' GPU back-ends, in the order ``auto`` and ``gpu`` try them
GPU_BACKENDS = ("OPTIX", "CUDA", "HIP", "ONEAPI", "METAL")


#: the driver library a back-end loads (where it is absent, Cycles' own probe only warns)
_DRIVER_LIBRARY = {"OPTIX": "cuda", "CUDA": "cuda", "HIP": "amdhip64", "ONEAPI": "ze_loader"}


def _driver_present(backend: str) -> bool:
    if backend == "METAL":
        return sys.platform == "darwin"
    return ctypes.util.find_library(_DRIVER_LIBRARY[backend]) is not None


def gpu_devices() -> tuple[str, list[str]]:
    """The first GPU back-end Cycles can use here and its devices' names ("", [] if none)."""
    prefs = bpy.context.preferences.addons["cycles"].preferences
    for backend in GPU_BACKENDS:
        if not _driver_present(backend):
            continue
        try:
            prefs.compute_device_type = backend
        except TypeError:  # not built into this Blender, or not this platform's
            continue
        prefs.refresh_devices()
        found = [d for d in prefs.devices if d.type == backend]
        if found:
            for d in prefs.devices:
                d.use = d.type == backend
            return backend, [d.name for d in found]
    prefs.compute_device_type = "NONE"
    return "", []


def select_device(scene: bpy.types.Scene, choice: str) -> str:
    """Set Cycles' device for ``choice`` (auto, cpu, gpu) and return what renders, e.g.
    ``"CPU"`` or ``"OPTIX: NVIDIA H100"``.

    Raises
    ------
    InputError
        ``gpu`` on a machine where Cycles finds no GPU.
    """
    backend, names = gpu_devices() if choice != "cpu" else ("", [])
    if not names:
        if choice == "gpu":
            raise InputError(
                "render.device gpu: Cycles finds no GPU here (tried "
                f"{', '.join(GPU_BACKENDS)}); use auto or cpu"
            )
        scene.cycles.device = "CPU"
        return "CPU"
    scene.cycles.device = "GPU"
    return f"{backend}: {', '.join(names)}"


def _node_trees() -> Iterator[bpy.types.NodeTree]:
    for block in (*bpy.data.materials, *bpy.data.worlds):
        if block.node_tree is not None:
            yield block.node_tree


def apply_camera(cam: bpy.types.Object, camera: CameraConfig) -> None:
    """Pinhole camera of the config: sensor fitted horizontally, no shift (cx, cy centred)."""
    d = cam.data
    d.type = "PERSP"
    d.sensor_fit = "HORIZONTAL"
    d.sensor_width, d.sensor_height = camera.sensor_width_mm, camera.sensor_height_mm
    d.lens_unit = "MILLIMETERS"
    d.lens = camera.focal_length_mm
    d.shift_x = d.shift_y = 0.0
    d.clip_start, d.clip_end = camera.clip_start_m, camera.clip_end_m
    d.dof.use_dof = False
    cam.rotation_mode = "QUATERNION"


def blender_camera_pose(T_W_C: FloatArray) -> tuple[Vector, Quaternion]:
    """Location and orientation of Blender's camera object for the OpenCV pose ``T_W_C``."""
    M = Matrix(T_W_Cblender_from_T_W_C(T_W_C).tolist())
    return M.to_translation(), M.to_quaternion()


def pose_camera(scene: bpy.types.Scene, cam: bpy.types.Object, frame: FramePlan) -> None:
    """Put the camera at the frame's pose; with motion blur, key it across the blur window.

    Blender frame 1 is the frame's instant and one frame is one system step; the keys
    (``frame.exposure_keys``, ≤ 1 ms apart, linear in between) sit at fractional frames, so the
    shutter (``motion_blur_shutter`` frames, centred) sweeps the flight's own sub-step motion;
    Cycles samples the camera at every key (:func:`blender.vehicle.motion_steps`), not only at
    the window's start, centre and end (a vibration within the exposure would be lost).
    """
    cam.animation_data_clear()
    loc, q = blender_camera_pose(frame.T_W_C)
    fps = scene.render.fps / scene.render.fps_base
    if scene.render.use_motion_blur:
        cam.cycles.motion_steps = motion_steps(len(frame.exposure_keys))
        for tau, T in frame.exposure_keys:
            f = 1.0 + tau * fps
            loc_f, q_f = blender_camera_pose(T)
            q_f.make_compatible(q)
            cam.location, cam.rotation_quaternion = loc_f, q_f
            cam.keyframe_insert("location", frame=f)
            cam.keyframe_insert("rotation_quaternion", frame=f)
    cam.location, cam.rotation_quaternion = loc, q
    scene.frame_set(1)


def save_render(scene: bpy.types.Scene, path: Path, *, exr: bool) -> None:
    """Save the current Render Result: 8-bit sRGB PNG, or a float multilayer EXR of all passes."""
    _save_image(bpy.data.images["Render Result"], scene, path, exr=exr)


def save_linear_png(scene: bpy.types.Scene, rgba: np.ndarray, path: Path) -> None:
    """Save scene-linear ``rgba`` (H, W, 4), top row first, as the 8-bit PNG the scene's colour
    management makes of a render (the view transform, exposure and display of the preset): a
    supersampled frame's pixels after :func:`pipeline.supersample.reduce_passes`."""
    h, w = rgba.shape[:2]
    img = bpy.data.images.get(FRAME_IMAGE)
    if img is None or tuple(img.size) != (w, h):
        if img is not None:
            bpy.data.images.remove(img)
        img = bpy.data.images.new(FRAME_IMAGE, w, h, alpha=True, float_buffer=True)
    img.pixels.foreach_set(np.ascontiguousarray(rgba[::-1], np.float32).ravel())  # bottom row first
    _save_image(img, scene, path, exr=False)


def _save_image(img: bpy.types.Image, scene: bpy.types.Scene, path: Path, *, exr: bool) -> None:
    s = scene.render.image_settings
    if exr:
        s.media_type = "MULTI_LAYER_IMAGE"
        # uncompressed: the renderer reads it back at once and deletes it
        s.file_format, s.color_depth, s.exr_codec = "OPEN_EXR_MULTILAYER", "32", "NONE"
    else:
        s.media_type = "IMAGE"
        s.file_format, s.color_mode, s.color_depth, s.compression = "PNG", "RGB", "8", 15
    try:
        with native_output_silenced():
            img.save_render(filepath=str(path), scene=scene)
    except RuntimeError as e:  # a full disk, an unwritable folder
        free = shutil.disk_usage(path.parent).free if path.parent.is_dir() else 0
        reason = "No space left on device" if free < 1 << 20 else str(e).strip().split("\n")[0]
        raise OutputError(f"{path}: cannot write: {reason}") from None


PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
PNG_TEXT_CHUNKS = (b"tEXt", b"zTXt", b"iTXt")


def strip_png_text(path: Path) -> None:
    """Drop the text chunks of a PNG in place (Cycles stores its render and sync times there,
    which would make identical renders differ byte for byte); pixels are untouched."""
    data = path.read_bytes()
    if not data.startswith(PNG_SIGNATURE):
        raise RuntimeError(f"{path}: not a PNG file")
    out, i = [PNG_SIGNATURE], len(PNG_SIGNATURE)
    while i < len(data):
        length = int.from_bytes(data[i : i + 4], "big")
        chunk = data[i : i + 12 + length]
        if chunk[4:8] not in PNG_TEXT_CHUNKS:
            out.append(chunk)
        i += 12 + length
    path.write_bytes(b"".join(out))


def read_depth_pass(path: Path) -> FloatArray:
    """The ``Depth.Z`` pass (H, W) [m] of a Blender multilayer EXR."""
    with OpenEXR.File(str(path)) as f:
        for part in f.parts:
            if DEPTH_PASS in part.channels:
                return np.asarray(part.channels[DEPTH_PASS].pixels, dtype=np.float32)
    raise RuntimeError(f"{path}: no {DEPTH_PASS} channel")


def read_combined_pass(path: Path) -> FloatArray:
    """The linear ``Combined`` RGB (H, W, 3) of a Blender multilayer EXR (scene-linear)."""
    with OpenEXR.File(str(path)) as f:  # the bindings group R, G, B, A into one channel
        for part in f.parts:
            if COMBINED_PASS in part.channels:
                return np.asarray(part.channels[COMBINED_PASS].pixels, dtype=np.float32)[..., :3]
    raise RuntimeError(f"{path}: no {COMBINED_PASS} channel")


def write_depth_exr(path: Path, depth_m: np.ndarray) -> None:
    """Single-channel (``Z``) float32 EXR, ZIP-compressed."""
    write_exr(path, {"Z": depth_m})


def rss_mib() -> float:
    """Resident set size of this process [MiB] (peak RSS where /proc is absent)."""
    try:
        pages = int(Path("/proc/self/statm").read_text().split()[1])
        return pages * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (OSError, ValueError, IndexError):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def render_frame(
    scene: bpy.types.Scene, cam: bpy.types.Object, plan: RenderPlan, frame: FramePlan, work: Path
) -> float:
    """Render one frame of ``plan`` to its PNG (and depth EXR, linear radiance and
    ground-truth passes) atomically, the PNG last; returns the render time [s]."""
    pose_camera(scene, cam, frame)
    vehicle = bpy.data.objects.get(VEHICLE_NAME)
    if vehicle is not None and frame.vehicle_keys:
        pose_vehicle(scene, vehicle, frame)
    clouds = bpy.data.objects.get(CLOUDS_NAME)
    if clouds is not None:  # their shadows drift with the frame's time
        vx, vy = clouds["velocity_m_s"]
        t = frame.timestamp_ns * 1e-9
        clouds.location = (vx * t, vy * t, clouds.location.z)
    scene.cycles.seed = frame.cycles_seed
    t0 = time.perf_counter()
    with native_output_silenced():
        bpy.ops.render.render(write_still=False)
    seconds = time.perf_counter() - t0
    passes = wants_passes(plan.preset)
    ch: dict[str, np.ndarray] = {}
    if frame.exr is not None or frame.linear is not None or passes or plan.preset.supersample > 1:
        ch = frame_passes(scene, plan.preset, work)
    if passes:
        write_passes(scene, plan, frame, ch)
    if frame.exr is not None:
        with atomic.atomic_path(frame.exr) as tmp:
            write_depth_exr(tmp, np.asarray(ch[DEPTH_PASS], np.float32))
    if frame.linear is not None:  # the sensor model (pipeline develop) starts from it
        with atomic.atomic_path(frame.linear) as tmp:
            write_linear_exr(tmp, np.asarray(ch[COMBINED_PASS], np.float32)[..., :3])
    with atomic.atomic_path(frame.png) as tmp:
        save_frame_png(scene, plan.preset, ch, tmp)
    return seconds


def frame_passes(scene: bpy.types.Scene, preset: RenderPreset, work: Path) -> dict[str, np.ndarray]:
    """Every pass of the current Render Result by channel name
    (:func:`pipeline.files.exr.read_exr_channels`), at the frame's pixels: a supersampled
    render's sub-pixels brought back by :func:`pipeline.supersample.reduce_passes`; read
    through a multilayer EXR in ``work``."""
    layers = work / "passes.exr"
    save_render(scene, layers, exr=True)
    ch = read_exr_channels(layers)  # every pass, read once
    if preset.supersample > 1:
        ch = reduce_passes(ch, preset.supersample, depth=DEPTH_PASS, index=INDEX_PASS,
                           normal=tuple(f"{NORMAL_PASS}.{a}" for a in "XYZ"))  # fmt: skip
    return ch


def save_frame_png(
    scene: bpy.types.Scene, preset: RenderPreset, ch: dict[str, np.ndarray], path: Path
) -> None:
    """The frame's 8-bit PNG at ``path``, without text chunks: Blender's own of the Render
    Result, or, supersampled, of the frame's pixels ``ch`` (:func:`frame_passes`)."""
    if preset.supersample > 1:
        save_linear_png(scene, ch[COMBINED_PASS], path)
    else:
        save_render(scene, path, exr=False)
    strip_png_text(path)


def prepare_scene(
    scene: bpy.types.Scene, plan: RenderPlan, scene_path: Path, device_choice: str | None = None
) -> tuple[bpy.types.Object, str]:
    """Check an opened world against ``plan``, draw its board as the preset says, set its
    camera and Cycles up (on ``device_choice``, default the config's ``render.device``: see
    :func:`select_device`); the camera and the device that renders.

    Raises
    ------
    InputError
        The world was built for another board or world config, or has no camera.
    """
    check_scene_record(plan, read_build_record(scene))
    draw_board(scene, plan.cfg.board, plan.preset.board_texels_per_square)
    cam = scene.objects.get(CAMERA_NAME)
    if cam is None or cam.type != "CAMERA":
        raise InputError(f"{scene_path}: no camera object {CAMERA_NAME!r}")
    scene.camera = cam
    apply_camera(cam, plan.cfg.camera)
    if any(f.vehicle_keys for f in plan.frames):  # a flown run: the vehicle in its world
        build_vehicle(scene, plan.cfg)
    else:
        remove_vehicle()
    fps = 1.0 / plan.dt_s if plan.dt_s > 0 else 100.0
    apply_preset(
        scene, plan.preset, plan.threads, fps, plan.blur_window_s, plan.row_exposure_fraction
    )
    enable_passes(scene, plan.preset)
    assign_instances(scene)
    choice = plan.cfg.render.device if device_choice is None else device_choice
    device = select_device(scene, choice)
    log.info("rendering on %s", device)
    bpy.context.preferences.edit.keyframe_new_interpolation_type = "LINEAR"
    return cam, device


def write_render_records(plan: RenderPlan, scene: bpy.types.Scene) -> None:
    """``cam0/render.yaml`` (preset, seed, scene record), ``cam0/sensor.yaml`` and the
    ground-truth passes' ``sensor.yaml`` (of a scene :func:`prepare_scene` set up), atomically."""
    paths = plan.paths
    if paths.camera:  # cam0's frame timestamps: the rig is triggered together
        write_cam_index(paths.cam, np.array(plan.timestamps_ns, np.int64))
    atomic.write_yaml_atomic(paths.render_log.with_name("render.yaml"), plan.record)
    sensor = camera_sensor_yaml(plan.cfg, plan.intrinsics, paths.camera)
    atomic.write_yaml_atomic(paths.cam_sensor, sensor)
    for path, doc in pass_yamls(plan, instance_table(scene)).items():
        atomic.write_yaml_atomic(path, doc)


# ---------------------------------------------------------------------------------------------
# The stage


@contextlib.contextmanager
def _run_lock(plan: RenderPlan) -> Iterator[None]:
    """Exclusive lock on the run's render (InputError if another render holds it)."""
    try:
        plan.paths.cam_frames.mkdir(parents=True, exist_ok=True)
        if plan.preset.depth:
            plan.paths.depth_frames.mkdir(parents=True, exist_ok=True)
        if plan.cfg.imaging.enabled:
            plan.paths.linear_frames.mkdir(parents=True, exist_ok=True)
        for folder, (_, _, flag) in zip(plan.paths.pass_folders, PASSES):
            if getattr(plan.preset, flag):
                folder.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(f"{plan.paths.mav0}: cannot write: {e.strerror}") from None
    busy = f"{plan.paths.root}: another render of this run is running"
    with atomic.exclusive_lock(plan.paths.mav0 / ".render.lock", busy):  # the whole rig's
        yield


def _remove_stale_temporaries(plan: RenderPlan) -> None:
    """Delete ``.tmp-*`` files a killed render left (we hold the run's lock)."""
    folders = (plan.paths.cam_frames, plan.paths.depth_frames, plan.paths.linear_frames,
               plan.paths.render_log.parent, *plan.paths.pass_folders)  # fmt: skip
    for folder in folders:
        if folder.is_dir():
            for p in folder.glob(".tmp-*"):
                p.unlink(missing_ok=True)


def render_run(
    run_dir: Path,
    preset_name: str | None = None,
    *,
    scene_path: Path = DEFAULT_SCENE,
    threads: int | None = None,
    device_choice: str | None = None,
    progress: bool = True,
) -> RenderResult:
    """Render every frame of run ``run_dir`` that is not complete yet.

    Parameters
    ----------
    run_dir : Path
        Run directory with ``config.yaml``, ground truth and ``cam0/data.csv``.
    preset_name : str, optional
        Render preset (default: the run config's ``render.preset``).
    scene_path : Path
        The world ``.blend`` (built by ``blender.scene`` for the run's board and world config).
    threads : int, optional
        Cycles CPU threads (default: every usable CPU). Output does not depend on it.
    device_choice : str, optional
        auto, cpu or gpu (default: the run config's ``render.device``).
    progress : bool
        Show a tqdm progress bar with ETA on stderr.

    Raises
    ------
    UserError
        Bad input (see :func:`pipeline.files.renderplan.plan_render` and
        :func:`blender.scene.open_world`); raised before anything is written.
    """
    plan = plan_render(Path(run_dir), preset_name, threads=threads)
    scene = open_world(Path(scene_path))
    n_cameras = rig_size(plan.cfg.camera)
    t_ns = np.array([f.timestamp_ns for f in plan.frames], np.int64)
    for cam in plan.paths.rig(n_cameras)[1:]:  # before any frame: the run's rig is known
        if not cam.cam.is_file():  # (rundir.frames_complete checks every camN/data.csv)
            write_cam_index(cam.cam, t_ns)
    n_todo, n_frames, times, device = 0, 0, [], "CPU"
    for k in range(n_cameras):  # cam0, then the rest of the rig
        if k:
            plan = plan_render(Path(run_dir), preset_name, threads=threads, camera=k)
        todo = len(plan.todo)
        seconds, device = _render_camera(scene, plan, scene_path, device_choice, progress)
        n_todo, n_frames, times = n_todo + todo, n_frames + len(plan.frames), times + seconds
    log.info("rendered %d frames, %d were complete", n_todo, n_frames - n_todo)
    return RenderResult(
        plan.paths.root, plan.preset_name, n_frames, n_todo, n_frames - n_todo,
        float(np.mean(times)) if times else float("nan"), device,
    )  # fmt: skip


def _render_camera(
    scene: bpy.types.Scene, plan: RenderPlan, scene_path: Path, device_choice: str | None,
    progress: bool,
) -> tuple[list[float], str]:  # fmt: skip
    """Render the frames of ``plan`` (one camera of the rig) not complete yet: their render
    times [s] and the device."""
    cam, device = prepare_scene(scene, plan, scene_path, device_choice)
    with _run_lock(plan):
        _remove_stale_temporaries(plan)
        write_render_records(plan, scene)
        rows = dict(plan.done)
        atomic.write_text_atomic(plan.paths.render_log, format_render_log(rows))
        todo = plan.todo
        times: list[float] = []
        work = Path(tempfile.mkdtemp(prefix="quadvision-render-"))
        camera = f" cam{plan.paths.camera}" if plan.paths.camera else ""
        try:
            bar = tqdm(
                total=len(plan.frames),
                initial=len(plan.frames) - len(todo),
                desc=f"render {plan.preset_name}{camera}",
                unit="frame",
                disable=not progress,
            )
            for frame in todo:
                seconds = render_frame(scene, cam, plan, frame, work)
                times.append(seconds)
                rows[frame.timestamp_ns] = (
                    f"{frame.timestamp_ns},{seconds:.4f},{plan.preset.samples},"
                    f"{frame.cycles_seed},{plan.threads},{rss_mib():.1f}"
                )
                atomic.write_text_atomic(plan.paths.render_log, format_render_log(rows))
                bar.update(1)
            bar.close()
        finally:
            shutil.rmtree(work, ignore_errors=True)
    return times, device


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m blender.render --run DIR [--preset NAME] [--scene FILE] [--threads N]``."""
    p = OneLineParser(prog="python -m blender.render", description=__doc__.splitlines()[0])
    p.add_argument("--run", required=True, type=Path, help="run directory to render")
    p.add_argument("--preset", "--quality", dest="preset", metavar="NAME",
                   help="render preset (test, fast, paper, high; default from config)")  # fmt: skip
    p.add_argument("--scene", type=Path, default=DEFAULT_SCENE, help="world .blend")
    p.add_argument("--threads", type=int, default=0, help="Cycles threads (0: all usable CPUs)")
    p.add_argument("--device", choices=("auto", "cpu", "gpu"),
                   help="where Cycles renders (default: the config's render.device)")  # fmt: skip
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--error-file", type=Path, help=argparse.SUPPRESS)  # see launch_renderer
    args = p.parse_args(argv)

    def work() -> int:
        res = render_run(args.run, args.preset, scene_path=args.scene, threads=args.threads,
                         device_choice=args.device, progress=not args.no_progress)  # fmt: skip
        print(f"{res.run_dir}: {res.n_rendered} frames rendered ({res.preset_name}, on "
              f"{res.device}), {res.n_skipped} already complete, "
              f"{res.n_frames} in all")  # fmt: skip
        return 0

    return run_user_errors(work, args.error_file)


if __name__ == "__main__":
    sys.exit(main())
