"""The ground-truth passes of a render (``render.presets.*.segmentation``, ``normals``,
``flow``): Cycles' passes switched on, read back from the frame's multilayer EXR and written
beside ``cam0`` as EuRoC-style folders (the maths: :mod:`pipeline.passes`).

- ``mav0/seg0/data/<ns>.png``: 8-bit class ids (:data:`pipeline.passes.CLASSES`);
- ``mav0/inst0/data/<ns>.png``: 16-bit instance ids, one per object of the world (0: the sky),
  named with their class in ``inst0/sensor.yaml``;
- ``mav0/normal0/data/<ns>.exr``: unit normals ``X, Y, Z`` in the camera frame (0: the sky);
- ``mav0/flow0/data/<ns>.exr``: the motion field [px] to the next frame (``forward_dx``,
  ``forward_dy``) and to the previous one (``backward_dx``, ``backward_dy``), NaN at the
  run's ends and where there is no depth.

Each file is written atomically before the frame's PNG, so a frame whose PNG exists has all of
its passes (the render's resume rule).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import bpy
import cv2
import numpy as np

from pipeline.config import BoardConfig, RenderPreset
from pipeline.files import atomic
from pipeline.files.exr import write_exr
from pipeline.files.renderplan import FramePlan, RenderPlan
from pipeline.geometry import FloatArray
from pipeline.passes import CLASS_ID, CLASSES, motion_field_px, normals_in_camera, object_class
from pipeline.passes import split_margin as split_margin_px

INDEX_PASS = "ViewLayer.Object Index.X"
NORMAL_PASS = "ViewLayer.Normal"
DEPTH_PASS = "ViewLayer.Depth.Z"


def wants_passes(preset: RenderPreset) -> bool:
    """The preset writes any ground-truth pass."""
    return preset.segmentation or preset.normals or preset.flow


def enable_passes(scene: bpy.types.Scene, preset: RenderPreset) -> None:
    """Switch Cycles' object-index and normal passes on as the preset asks."""
    layer = scene.view_layers[0]
    layer.use_pass_object_index = preset.segmentation
    layer.use_pass_normal = preset.normals


def _meshes(scene: bpy.types.Scene) -> list[bpy.types.Object]:
    return sorted((o for o in scene.objects if o.type == "MESH"), key=lambda o: o.name)


def assign_instances(scene: bpy.types.Scene) -> None:
    """Give every mesh object of ``scene`` its instance id as Cycles' ``pass_index``: 1, 2, ...
    in name order, so a world's ids do not depend on the order it was built in."""
    for i, obj in enumerate(_meshes(scene), start=1):
        obj.pass_index = i


def instance_table(scene: bpy.types.Scene) -> list[dict[str, Any]]:
    """``[{id, name, class}]`` of the instances :func:`assign_instances` numbered (the table
    of ``inst0/sensor.yaml``)."""
    return [{"id": o.pass_index, "name": o.name, "class": object_class(o.name)}
            for o in _meshes(scene)]  # fmt: skip


def instance_classes(table: list[dict[str, Any]]) -> np.ndarray:
    """Class id (uint8) by instance id, from :func:`assign_instances`'s table (0: background)."""
    lut = np.zeros(max((row["id"] for row in table), default=0) + 1, np.uint8)
    for row in table:
        lut[row["id"]] = CLASS_ID[row["class"]]
    return lut


def pass_yamls(plan: RenderPlan, table: list[dict[str, Any]]) -> dict[Path, dict[str, Any]]:
    """The ``sensor.yaml`` of each pass folder the preset writes."""
    p, m = plan.preset, plan.paths
    K = plan.intrinsics
    common = {"rate_hz": plan.cfg.sim.rate_hz / plan.cfg.sim.camera_every_n_steps,
              "resolution": [K.width_px, K.height_px],
              "intrinsics": [K.fx, K.fy, K.cx, K.cy]}  # fmt: skip
    out: dict[Path, dict[str, Any]] = {}
    if p.segmentation:
        out[m.seg_frames.parent / "sensor.yaml"] = {
            "sensor_type": "segmentation", **common,
            "comment": "8-bit PNG, one class id a pixel (the object its first sample hit; "
            "the print's margin from where its ray meets the sheet)",
            "classes": {i: name for i, name in enumerate(CLASSES)},
        }  # fmt: skip
        out[m.inst_frames.parent / "sensor.yaml"] = {
            "sensor_type": "instance_segmentation", **common,
            "comment": "16-bit PNG, one instance id a pixel (0: the sky)",
            "instances": table,
        }  # fmt: skip
    if p.normals:
        out[m.normal_frames.parent / "sensor.yaml"] = {
            "sensor_type": "normals", **common,
            "comment": "EXR X, Y, Z: the shading normal (bump mapping included) in the camera "
            "frame (OpenCV: x right, y down, z forward), unit length; 0 on the sky",
        }  # fmt: skip
    if p.flow:
        out[m.flow_frames.parent / "sensor.yaml"] = {
            "sensor_type": "optical_flow", **common,
            "comment": "EXR forward_dx, forward_dy (to the next frame), backward_dx, "
            "backward_dy (to the previous one) [px], OpenCV's (dx, dy): the motion field of a "
            "static world from depth and the two camera poses (what moves on its own, cloud "
            "shadows, and occlusion are not in it); NaN at the run's ends and on the sky",
        }  # fmt: skip
    return out


def segmentation(
    ch: dict[str, np.ndarray], table: list[dict[str, Any]], depth_m: FloatArray, K: FloatArray,
    T_W_C: FloatArray, board: BoardConfig,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """(class ids uint8, instance ids uint16), each (H, W), of a render's passes ``ch``
    (:func:`pipeline.files.exr.read_exr_channels`) with instance ``table``, the margin split
    off the board by depth and pose."""
    ids = np.rint(ch[INDEX_PASS]).astype(np.int64)
    lut = instance_classes(table)
    ids[(ids < 0) | (ids >= len(lut))] = 0
    return split_margin_px(lut[ids], depth_m, K, T_W_C, board), ids.astype(np.uint16)


def camera_normals(ch: dict[str, np.ndarray], T_W_C: FloatArray) -> np.ndarray:
    """Unit normals (H, W, 3) float32 in the camera frame of a render's passes ``ch``."""
    n_W = np.stack([ch[f"{NORMAL_PASS}.{a}"] for a in "XYZ"], axis=-1)
    return normals_in_camera(n_W, T_W_C).astype(np.float32)


def _write_png(path: Path, image: np.ndarray) -> None:
    with atomic.atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), image, [cv2.IMWRITE_PNG_COMPRESSION, 6]):
            raise OSError(f"{path}: cannot write")


def neighbours(plan: RenderPlan, frame: FramePlan) -> tuple[FloatArray | None, FloatArray | None]:
    """The previous and the next frame's ``T_W_C`` of ``frame`` in ``plan`` (None at the ends)."""
    j = next(k for k, f in enumerate(plan.frames) if f.timestamp_ns == frame.timestamp_ns)
    prev = plan.frames[j - 1].T_W_C if j > 0 else None
    nxt = plan.frames[j + 1].T_W_C if j + 1 < len(plan.frames) else None
    return prev, nxt


def write_passes(
    scene: bpy.types.Scene, plan: RenderPlan, frame: FramePlan, ch: dict[str, np.ndarray]
) -> None:
    """Write ``frame``'s passes from the channels ``ch`` of its multilayer EXR
    (:func:`pipeline.files.exr.read_exr_channels`; the flow to its :func:`neighbours` in
    ``plan``)."""
    p, paths, t = plan.preset, plan.paths, frame.timestamp_ns
    K = plan.intrinsics.K
    depth = ch[DEPTH_PASS].astype(np.float64) if p.depth else None
    if p.segmentation and depth is not None:
        classes, ids = segmentation(ch, instance_table(scene), depth, K, frame.T_W_C,
                                    plan.cfg.board)  # fmt: skip
        seg, inst, _, _ = paths.pass_files(t)
        _write_png(seg, classes)
        _write_png(inst, ids)
    if p.normals:
        n_C = camera_normals(ch, frame.T_W_C)
        with atomic.atomic_path(paths.pass_files(t)[2]) as tmp:
            write_exr(tmp, {a: n_C[..., k] for k, a in enumerate("XYZ")})
    if p.flow and depth is not None:
        nan = np.full((*depth.shape, 2), np.nan)
        prev, nxt = neighbours(plan, frame)
        fwd = motion_field_px(depth, K, frame.T_W_C, nxt) if nxt is not None else nan
        bwd = motion_field_px(depth, K, frame.T_W_C, prev) if prev is not None else nan
        with atomic.atomic_path(paths.pass_files(t)[3]) as tmp:
            write_exr(tmp, {"forward_dx": fwd[..., 0], "forward_dy": fwd[..., 1],
                            "backward_dx": bwd[..., 0], "backward_dy": bwd[..., 1]})  # fmt: skip
