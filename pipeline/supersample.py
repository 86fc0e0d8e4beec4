"""A supersampled render brought to its frame's pixels (``render.presets.*.supersample``).

A preset with ``supersample: s`` renders every pixel as ``s × s`` sub-pixels; at one sample a
sub-pixel Cycles traces each of them through its centre (docs/rendering.md "One sample, as a
game engine draws"), so a pixel is the mean of an ordered ``s × s`` grid of point samples: the
same antialiasing in every pixel, where the samples of one pixel land at random places in it
and carry their own noise along every edge. This module brings the sub-pixels' passes to the
frame's pixels, as a pure function of them:

- the colour (``Combined``) and any other channel not named below: the mean of the sub-pixels
  (the radiance integrated over the pixel by the ordered grid);
- depth, normals and the object index from the surface most of the pixel's sub-pixels see:
  sub-pixels see one surface when they carry one object index (where the pass is there) and
  inverse depths within :data:`ONE_SURFACE_REL` of each other; the nearest surface is taken when
  it holds at least half of the sub-pixels, else the nearest of the rest, and so on. The depth
  is the harmonic mean of that surface's sub-pixels (over the whole pixel it is the depth at
  the pixel's centre exactly on a plane: a plane's inverse planar depth is affine in the
  image), the normal their normalised mean, the index theirs. On an object's outline the pixel
  is the object's where it covers most of it (its centre on the object, for a straight
  outline), and its depth is one surface's, never a blend of two.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

#: sub-pixels whose inverse depths differ by at most this fraction of their largest see one
#: surface (a plane seen at 70° from its normal changes its depth by ≈ 0.3 % across a 640 x 360
#: pixel; a 1 cm leaf on the ground 3 m below is 0.3 %: one surface, its depth blended by < 1 cm)
ONE_SURFACE_REL = 0.02


def _sub_pixels(a: np.ndarray, s: int) -> list[np.ndarray]:
    """The ``s * s`` sub-pixel planes (H/s, W/s, ...) of an (H, W, ...) array, as views."""
    return [a[i::s, j::s] for i in range(s) for j in range(s)]


def _mean(a: np.ndarray, s: int) -> np.ndarray:
    """Each pixel's mean of its sub-pixels, float32."""
    planes = _sub_pixels(np.asarray(a, np.float32), s)
    return np.asarray(sum(planes[1:], planes[0].copy()) / np.float32(len(planes)), np.float32)


def reduce_passes(
    channels: Mapping[str, np.ndarray],
    s: int,
    *,
    depth: str,
    normal: tuple[str, str, str] | None = None,
    index: str | None = None,
) -> dict[str, np.ndarray]:
    """The frame's passes from those of its ``s × s`` sub-pixels (module docstring).

    Parameters
    ----------
    channels : mapping name → (H·s, W·s) or (H·s, W·s, C) array
        Every channel of the supersampled render (float; depth [m], planar along z_C).
    s : int
        Sub-pixels a pixel along each axis (1: the channels unchanged).
    depth : str
        The depth channel's name (needed to tell one surface from several).
    normal : (str, str, str), optional
        The names of the normal's X, Y, Z channels.
    index : str, optional
        The object-index channel's name.

    Returns
    -------
    dict
        Every channel at (H, W[, C]), float32 (the index: its integer values as float32).

    Raises
    ------
    ValueError
        A channel's size is not a multiple of ``s``, or the depth channel is missing.
    """
    if s == 1:
        return {k: np.asarray(v) for k, v in channels.items()}
    if depth not in channels:
        raise ValueError(f"supersampled passes need the depth channel {depth!r}")
    for k, v in channels.items():
        if v.shape[0] % s or v.shape[1] % s:
            raise ValueError(f"{k}: {v.shape[1]} x {v.shape[0]} is not a multiple of {s}")
    index = index if index is not None and index in channels else None
    normal = normal if normal is not None and all(n in channels for n in normal) else None
    # depth, the index and the normal come from the chosen surface below, the rest is the mean
    own = {depth, *([index] if index is not None else []), *(normal or ())}
    out = {k: _mean(v, s) for k, v in channels.items() if k not in own}
    # sub-pixels along axis 0: (s*s, H, W), so each reduction runs over whole planes
    z = np.stack(_sub_pixels(np.asarray(channels[depth], np.float64), s))
    inv = 1.0 / np.maximum(z, 1e-12)  # [1/m]
    ids = None
    if index is not None:
        ids = np.rint(np.stack(_sub_pixels(np.asarray(channels[index], np.float64), s)))
    # most pixels see one surface: the loop of surface_of_pixel only for the others
    top = inv.max(axis=0)
    one = top - inv.min(axis=0) <= ONE_SURFACE_REL * top
    if ids is not None:
        one &= np.all(ids == ids[:1], axis=0)
    chosen = np.ones(inv.shape, bool)
    several = ~one
    if several.any():
        chosen[:, several] = surface_of_pixel(
            inv[:, several].T, None if ids is None else ids[:, several].T
        ).T
    out[depth] = (chosen.sum(axis=0) / np.where(chosen, inv, 0.0).sum(axis=0)).astype(np.float32)
    if index is not None and ids is not None:
        out[index] = np.max(np.where(chosen, ids, -np.inf), axis=0).astype(np.float32)
    if normal is not None:
        planes = [np.stack(_sub_pixels(np.asarray(channels[n], np.float64), s)) for n in normal]
        mean = np.stack([np.where(chosen, p, 0.0).sum(axis=0) for p in planes], axis=-1)
        norm = np.linalg.norm(mean, axis=-1, keepdims=True)
        mean = np.divide(mean, norm, out=np.zeros_like(mean), where=norm > 0)
        for axis, name in enumerate(normal):
            out[name] = mean[..., axis].astype(np.float32)
    return {k: out[k] for k in channels}  # in the channels' order


def surface_of_pixel(inv_depth: np.ndarray, ids: np.ndarray | None = None) -> np.ndarray:
    """(..., n) bool: the sub-pixels of the surface each pixel takes (module docstring), from
    its ``n`` sub-pixels' inverse depths ``inv_depth`` (..., n) [1/m] and object indices
    ``ids``."""
    remaining = np.ones(inv_depth.shape, bool)
    chosen = np.zeros(inv_depth.shape, bool)
    open_px = np.ones(inv_depth.shape[:-1], bool)  # pixels whose surface is not chosen yet
    for _ in range(inv_depth.shape[-1]):
        masked = np.where(remaining, inv_depth, -np.inf)
        nearest = masked.max(axis=-1, keepdims=True)
        front = remaining & (inv_depth >= nearest * (1.0 - ONE_SURFACE_REL))
        if ids is not None:  # the nearest sub-pixel's object only
            k = np.argmax(masked, axis=-1)[..., None]
            front &= ids == np.take_along_axis(ids, k, axis=-1)
        take = open_px & (2 * front.sum(axis=-1) >= remaining.sum(axis=-1))
        chosen |= front & take[..., None]
        open_px &= ~take
        remaining &= ~front
        if not open_px.any():
            break
    return chosen
