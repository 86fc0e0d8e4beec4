"""Scripting the world from your own code: open it, place the camera, add objects, render.

Runs in any Python that imports ``bpy`` (this project's venv: ``import blender.api``), headless.
Conventions are the README's: the world W is z up with the board's inner-corner grid centred on
the origin, x_W along its long side; camera poses are ``T_W_C`` (4 x 4, the OpenCV camera: x
right, y down, z along the optical axis), body poses ``p_W`` [m] and ``q_WB`` (w, x, y, z); the
camera sits on the body as ``camera.*`` mounts it; metres, seconds. ``docs/scripting.md``
walks through it; every example there is run by ``tests/test_scripting.py``.

One :class:`World` holds Blender's one open file: opening another replaces it.
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import bpy
import cv2
import numpy as np

from blender.nodes import bsdf_material
from blender.passes import (
    DEPTH_PASS,
    assign_instances,
    camera_normals,
    enable_passes,
    instance_table,
    segmentation,
)
from blender.render import (
    COMBINED_PASS,
    apply_camera,
    apply_preset,
    blender_camera_pose,
    frame_passes,
    save_frame_png,
    select_device,
)
from blender.scene import CAMERA_NAME, CLOUDS_NAME, build_world, draw_board
from blender.vehicle import remove_vehicle
from pipeline.camera import T_B_C_mounted, intrinsics
from pipeline.config import Config, load_config
from pipeline.errors import InputError
from pipeline.geometry import FloatArray, quat_to_rotmat, transform


@dataclass(frozen=True)
class Frame:
    """One rendered frame and the camera that saw it."""

    image: np.ndarray  # (H, W, 3) uint8 RGB: Blender's sRGB 8-bit output, before the sensor model
    linear_rgb: np.ndarray  # (H, W, 3) float32 scene-linear radiance
    depth_m: np.ndarray | None  # (H, W) float32 depth along the optical axis [m] (preset depth)
    K: FloatArray  # (3, 3) OpenCV intrinsics at the preset's resolution [px]
    T_W_C: FloatArray  # (4, 4) the camera's pose
    # with render(passes=True): the class (pipeline.passes.CLASSES) and the instance id
    # (World.instances) of each pixel, (H, W) uint8 / uint16, and its unit normal in the
    # camera frame (H, W, 3); None otherwise
    class_ids: np.ndarray | None = None
    instance_ids: np.ndarray | None = None
    normals_C: np.ndarray | None = None


class World:
    """The world of a config, built in this process (:func:`blender.scene.build_world`)."""

    def __init__(self, cfg: Config) -> None:
        self.cfg = cfg
        self.scene = build_world(cfg)
        self.camera = self.scene.objects[CAMERA_NAME]
        self.scene.camera = self.camera
        apply_camera(self.camera, cfg.camera)
        remove_vehicle()
        self.T_W_C: FloatArray = np.eye(4)
        self._texels = -1  # the board's drawing (texels a square) last applied
        self.set_camera_pose(transform(np.diag([1.0, -1.0, -1.0]), [0.0, 0.0, 3.0]))

    @classmethod
    def open(cls, config: Config | str | Path | None = None) -> World:
        """The world of ``config``: a Config, a YAML file over ``configs/default.yaml``, or
        None (the defaults). The camera starts 3 m above the board, looking straight down."""
        cfg = config if isinstance(config, Config) else load_config(config)
        return cls(cfg)

    def set_camera_pose(self, T_W_C: FloatArray) -> None:
        """Put the camera at ``T_W_C`` (4 x 4, OpenCV camera in W)."""
        T = np.asarray(T_W_C, float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise InputError(f"T_W_C: expected a finite 4 x 4 transform, got shape {T.shape}")
        self.T_W_C = T
        self.camera.animation_data_clear()
        self.camera.location, self.camera.rotation_quaternion = blender_camera_pose(T)

    def set_body_pose(self, p_W: FloatArray, q_WB: FloatArray) -> FloatArray:
        """Put the vehicle's body at ``p_W`` [m], ``q_WB`` (wxyz): the camera goes where the
        config mounts it (``T_W_B @ T_B_C``, with any mount error); returns that ``T_W_C``."""
        T_W_B = transform(quat_to_rotmat(np.asarray(q_WB, float)), np.asarray(p_W, float))
        T_W_C = T_W_B @ T_B_C_mounted(self.cfg.camera)
        self.set_camera_pose(T_W_C)
        return T_W_C

    def add_mesh(self, name: str, vertices_W: FloatArray, faces: list[tuple[int, ...]],
                 albedo: float | tuple[float, float, float] = 0.5) -> bpy.types.Object:  # fmt: skip
        """A mesh of ``vertices_W`` (N, 3) [m, in W] and ``faces`` (vertex indices, outward by
        the right-hand rule), a rough diffuse of ``albedo`` (grey, or linear RGB); it casts
        shadows and shows in the depth pass."""
        rgb = (albedo,) * 3 if np.isscalar(albedo) else tuple(albedo)  # type: ignore[arg-type]
        mat, bsdf = bsdf_material(f"{name} material", 1.0, "ShaderNodeBsdfDiffuse")
        bsdf.inputs["Color"].default_value = (*(float(c) for c in rgb), 1.0)
        mesh = bpy.data.meshes.new(name)
        mesh.from_pydata([tuple(map(float, v)) for v in np.asarray(vertices_W)], [], faces)
        mesh.materials.append(mat)
        mesh.update()
        obj = bpy.data.objects.new(name, mesh)
        self.scene.collection.objects.link(obj)
        return obj

    def add_box(self, name: str, size_m: tuple[float, float, float],
                centre_W: tuple[float, float, float],
                albedo: float | tuple[float, float, float] = 0.5) -> bpy.types.Object:  # fmt: skip
        """An axis-aligned box of ``size_m`` (x, y, z) [m] centred on ``centre_W`` [m]."""
        h = np.asarray(size_m, float) / 2.0
        c = np.asarray(centre_W, float)
        corners = [c + h * np.array([sx, sy, sz]) for sz in (-1, 1) for sy in (-1, 1)
                   for sx in (-1, 1)]  # fmt: skip
        faces = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2),
                 (1, 3, 7, 5)]  # fmt: skip
        return self.add_mesh(name, np.array(corners), faces, albedo)

    def intrinsics(self, preset: str = "test") -> FloatArray:
        """K (3 x 3) of the camera at preset ``preset``'s resolution."""
        p = self.cfg.preset(preset)
        return intrinsics(self.cfg.camera, p.width_px, p.height_px).K

    def instances(self) -> list[dict[str, object]]:
        """``[{id, name, class}]``: the instance ids of :meth:`render`'s passes (every mesh
        object, your own included, numbered in name order)."""
        assign_instances(self.scene)
        return instance_table(self.scene)

    def render(self, preset: str = "test", *, seed: int = 0, time_s: float = 0.0,
               passes: bool = False) -> Frame:  # fmt: skip
        """Render one still frame (no motion blur) at preset ``preset``: the image, its linear
        radiance, its depth (if the preset has ``depth``), K and the pose. ``seed``: Cycles'
        sampling seed; ``time_s``: where the clouds have drifted to; ``passes``: the
        segmentation and the normals too (the preset needs ``depth``)."""
        p = self.cfg.preset(preset)
        if passes and not p.depth:
            raise InputError(f"render passes: preset {preset!r} writes no depth")
        scene = self.scene
        if p.board_texels_per_square != self._texels:  # the print as this preset draws it
            draw_board(scene, self.cfg.board, p.board_texels_per_square)
            self._texels = p.board_texels_per_square
        apply_preset(scene, p, threads=len(os.sched_getaffinity(0)), fps=100.0)
        enable_passes(scene, dataclasses.replace(p, segmentation=passes, normals=passes))
        table = self.instances() if passes else []
        select_device(scene, self.cfg.render.device)
        clouds = bpy.data.objects.get(CLOUDS_NAME)
        if clouds is not None:
            vx, vy = clouds["velocity_m_s"]
            clouds.location = (vx * time_s, vy * time_s, clouds.location.z)
        scene.cycles.seed = int(seed)
        bpy.ops.render.render(write_still=False)
        with tempfile.TemporaryDirectory(prefix="quadvision-api-") as tmp:
            ch = frame_passes(scene, p, Path(tmp))  # at the frame's pixels, supersampled or not
            png = Path(tmp) / "frame.png"
            save_frame_png(scene, p, ch, png)
            image = cv2.imread(str(png), cv2.IMREAD_COLOR)[..., ::-1].copy()
        linear = np.asarray(ch[COMBINED_PASS], np.float32)[..., :3]
        depth = np.asarray(ch[DEPTH_PASS], np.float32) if p.depth else None
        K = self.intrinsics(preset)
        if not passes or depth is None:
            return Frame(image, linear, depth, K, self.T_W_C.copy())
        classes, ids = segmentation(ch, table, depth, K, self.T_W_C, self.cfg.board)
        return Frame(image, linear, depth, K, self.T_W_C.copy(), classes, ids,
                     camera_normals(ch, self.T_W_C))  # fmt: skip
