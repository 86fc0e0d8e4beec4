"""Ground-truth passes of a rendered frame: segmentation classes, normals in the camera frame,
and the motion field (optical flow of a static world) from depth and the camera's poses.

Pure NumPy on what the renderer reads out of Cycles' passes (``blender/passes.py``):

- **Segmentation.** Cycles' object-index pass gives every pixel the instance id of the object
  its first sample hit (no anti-aliasing: an id, not a blend). :data:`CLASSES` names the
  classes; :func:`object_class` gives an object's class from its name in the world. The print
  is one object (its squares and its white margin), so :func:`split_margin` tells them apart
  from where the pixel's ray meets the sheet (depth and pose): ``margin`` outside the squares'
  rectangle.
- **Normals.** Cycles' normal pass is the shading normal (bump mapping included) in the world
  frame, averaged over the pixel's samples; :func:`normals_in_camera` turns it into the OpenCV
  camera frame C (x right, y down, z along the optical axis) and renormalises it.
- **Motion field.** :func:`motion_field_px` moves each pixel's 3-D point (its depth along the
  optical axis, Cycles' one-sample Z pass) from the camera at one pose to the camera at
  another: the flow ``(dx, dy)`` [px] in OpenCV's convention (to the column and row where the
  point is seen in the other frame, minus where it is). It is the optical flow of a static world
  and is exact there; it knows nothing of what moves on its own (a cloud's shadow, the
  vehicle's parts) nor of occlusion (a point hidden in the other frame still gets its flow).
  Cycles' vector pass is the renderer's own flow, but only without motion blur; this is used
  whatever the blur, and the vector pass checks it (tests/test_passes.py).
"""

from __future__ import annotations

import numpy as np

from pipeline.config import BoardConfig
from pipeline.geometry import FloatArray

#: the ground-truth passes, in the order of a run's folders: (folder stem, ``segN``...; ROS topic
#: suffix, ``/camN/...``; the preset's flag that writes it)
PASSES = (("seg", "segmentation", "segmentation"), ("inst", "instances", "segmentation"),
          ("normal", "normals", "normals"), ("flow", "flow", "flow"))  # fmt: skip

#: the segmentation's classes, by id (the PNG's value)
CLASSES = ("background", "board", "margin", "backing", "ground", "grass", "kerb", "stone",
           "leaf", "twig", "box", "cone", "vehicle", "other")  # fmt: skip
CLASS_ID = {name: i for i, name in enumerate(CLASSES)}

#: an object's class from the start of its name in the world (blender/scene.py, ground.py,
#: vehicle.py name them); the first match wins
_NAME_CLASSES = (("board", "board"), ("backing", "backing"), ("ground", "ground"),
                 ("grass", "grass"), ("tuft", "grass"), ("kerb", "kerb"), ("stone", "stone"),
                 ("leaf", "leaf"), ("twig", "twig"), ("box", "box"), ("cone", "cone"),
                 ("Vehicle", "vehicle"))  # fmt: skip


def object_class(name: str) -> str:
    """The class of the world's object called ``name`` (``other`` for one of the user's)."""
    for prefix, cls in _NAME_CLASSES:
        if name == prefix or name.startswith(prefix + " ") or name.startswith(prefix + "."):
            return cls
    return "other"


def pixel_rays_C(K: FloatArray, width: int, height: int) -> FloatArray:
    """Each pixel centre's ray (H, W, 3) in the camera frame, scaled to z = 1."""
    u = np.arange(width, dtype=np.float64)
    v = np.arange(height, dtype=np.float64)
    x = (u[None, :] - K[0, 2]) / K[0, 0]
    y = (v[:, None] - K[1, 2]) / K[1, 1]
    return np.stack(np.broadcast_arrays(x, y, np.ones((height, width))), axis=-1)


def points_W(depth_m: FloatArray, K: FloatArray, T_W_C: FloatArray) -> FloatArray:
    """The 3-D point (H, W, 3) [m, in W] each pixel sees at its depth along the optical axis."""
    H, W = depth_m.shape
    with np.errstate(invalid="ignore"):  # the sky's infinite depth: NaN points
        p_C = pixel_rays_C(K, W, H) * np.asarray(depth_m, np.float64)[..., None]
        return p_C @ T_W_C[:3, :3].T + T_W_C[:3, 3]


def motion_field_px(
    depth_m: FloatArray, K: FloatArray, T_W_C_from: FloatArray, T_W_C_to: FloatArray
) -> FloatArray:
    """The flow (H, W, 2) [px, (dx, dy)] of each pixel of the camera at ``T_W_C_from`` (depth
    ``depth_m`` along its optical axis) to where the camera at ``T_W_C_to`` sees the same point
    (module docstring); NaN where there is no depth (the sky) or the point is behind the other
    camera."""
    depth = np.asarray(depth_m, np.float64)
    H, W = depth.shape
    p = points_W(depth, K, T_W_C_from)
    T_C_W = np.linalg.inv(T_W_C_to)
    q = p @ T_C_W[:3, :3].T + T_C_W[:3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = K[0, 0] * q[..., 0] / q[..., 2] + K[0, 2]
        v = K[1, 1] * q[..., 1] / q[..., 2] + K[1, 2]
    flow = np.stack([u - np.arange(W)[None, :], v - np.arange(H)[:, None]], axis=-1)
    bad = ~np.isfinite(depth) | (depth <= 0.0) | (q[..., 2] <= 0.0)
    flow[bad] = np.nan
    return flow


def normals_in_camera(normal_W: FloatArray, T_W_C: FloatArray) -> FloatArray:
    """Unit normals (H, W, 3) in the camera frame of world-frame normals; 0 where none (the
    sky: a zero normal)."""
    n = np.asarray(normal_W, np.float64) @ T_W_C[:3, :3]  # R_C_W n = (R_W_C^T n)
    norm = np.linalg.norm(n, axis=-1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(norm > 1e-6, n / norm, 0.0)


def split_margin(
    classes: np.ndarray, depth_m: FloatArray, K: FloatArray, T_W_C: FloatArray, board: BoardConfig
) -> np.ndarray:
    """``classes`` (H, W, uint8) with the board's pixels outside the squares' rectangle (where
    their rays meet the sheet, from depth and pose) made ``margin``."""
    out = classes.copy()
    on_board = out == CLASS_ID["board"]
    if not on_board.any():
        return out
    p = points_W(np.where(on_board, depth_m, 1.0), K, T_W_C)
    hx, hy = board.squares_x * board.square_m / 2.0, board.squares_y * board.square_m / 2.0
    outside = (np.abs(p[..., 0]) > hx) | (np.abs(p[..., 1]) > hy)
    out[on_board & outside] = CLASS_ID["margin"]
    return out
