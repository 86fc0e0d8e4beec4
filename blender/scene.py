"""Build the world (``scenes/world.blend``) from the config: chessboard, ground, sun and sky.

``python -m blender.scene [--config FILE] [--out PATH]`` (``make scene``) rebuilds the file from
scratch, so the committed ``.blend`` is a pure function of this script and the config's
``board`` and ``world`` sections: :func:`pipeline.files.world.world_inputs`, the one definition
of a world's inputs. That build record is stored in the scene as the custom property
:data:`BUILD_KEY`; the renderer and the tests compare it with the config they use. The camera
object it holds is a placeholder the renderer re-poses and re-configures for every run.

Geometry (world frame W of the README): the print's top surface lies exactly at z = 0,
the inner-corner grid is centred on the origin and x_W runs along the long side (``squares_x``).
Each square is its own quad carrying the print's black or white material, so the edges are
exact (no texture filtering is involved). The sheet lies on its backing (``board.backing``:
a foam board or cardboard slab a little larger, :func:`build_backing`) or on the ground, whose
plane sits ``world.ground_offset_m`` below z = 0.
"""

from __future__ import annotations

import json
import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import bpy
import numpy as np

from blender._cli import OneLineParser, native_output_silenced, run_user_errors
from blender.ground import build_ground
from blender.nodes import Shader, Socket, bsdf_material, rgba_input, rgba_output
from pipeline.board import (
    board_surface_z_m,
    cloud_mask,
    footprint_half_sides_m,
    sheet_half_extent_m,
    sheet_texture,
)
from pipeline.config import REPO_ROOT, BoardConfig, CameraConfig, Config, WorldConfig, load_config
from pipeline.errors import InputError, OutputError
from pipeline.files.world import world_inputs
from pipeline.sun import sun_lamp

DEFAULT_SCENE = REPO_ROOT / "scenes" / "world.blend"
BUILD_KEY = "quadvision_build"
BOARD_NAME = "board"
BACKING_NAME = "backing"
SHEET_IMAGE_NAME = "board_sheet"
PRINT_MATERIAL_NAME = "print"  # the print drawn as one image (board_texels_per_square > 0)
TEXELS_KEY = "texels_per_square"  # on the board's mesh: how it draws the printed face (0: squares)
SUN_NAME = "sun"
CLOUDS_NAME = "clouds"
CLOUD_HEIGHT_M = 50.0  # the clouds' shadow layer (only its shadow matters: it sets no scale)
CAMERA_NAME = "cam0"
SKY_RADIANCE_KEY = "uniform_radiance_rgb"  # on the world datablock: what the probe measured


# ---------------------------------------------------------------------------------------------
# Build record


def build_record(cfg: Config) -> dict[str, Any]:
    """What the world is built from (:func:`pipeline.files.world.world_inputs`)."""
    return world_inputs(cfg)


def read_build_record(scene: bpy.types.Scene) -> dict[str, Any]:
    """The build record stored in ``scene`` (InputError if the scene was not built here)."""
    raw = scene.get(BUILD_KEY)
    if not isinstance(raw, str):
        raise InputError(
            f"{bpy.data.filepath}: not a world built by blender.scene (no build record)"
        )
    record: dict[str, Any] = json.loads(raw)
    return record


# ---------------------------------------------------------------------------------------------
# Materials


#: the RMS of the fibre texture's two noises summed (Blender's Perlin fBm of these settings,
#: measured on renders: tests/test_print_shape.py), so that fibre_pct is the albedo's RMS
FIBRE_NOISE_RMS = 0.15


def _fibred(s: Shader, board: BoardConfig, colour: Socket) -> Socket:
    """``colour`` times the paper's fibre texture: ``1 + fibre_pct/100 · (n - 1) / RMS`` of the
    sum ``n`` of two noises on the sheet (fibres and flocs of 1-3 mm, cloudiness of 2-3 cm)."""
    if board.fibre_pct <= 0.0:
        return colour
    uv = s.coords("Object")
    n = s.math("ADD", s.noise(uv, 300.0, 3.0, 0.55), s.noise(uv, 40.0, 2.0, 0.5))
    k = board.fibre_pct / 100.0 / FIBRE_NOISE_RMS
    factor = s.math("ADD", s.math("MULTIPLY", s.math("SUBTRACT", n, 1.0), k), 1.0)
    return s.mix(colour, factor, 1.0, "MULTIPLY")  # the factor as a grey


def print_material(
    name: str, albedo: float, board: BoardConfig, *, toner: bool = False
) -> bpy.types.Material:
    """The matte print of linear albedo ``albedo`` (a rough specular layer of
    ``board.specular_level``; ``toner``: the black squares' sheen, ``toner_specular_level`` at
    ``toner_roughness``) with the paper's fibre texture (:func:`_fibred`)."""
    mat, bsdf = bsdf_material(name, board.toner_roughness if toner else board.roughness)
    level = board.toner_specular_level if toner else board.specular_level
    bsdf.inputs["Specular IOR Level"].default_value = level
    bsdf.inputs["Base Color"].default_value = (albedo, albedo, albedo, 1.0)
    colour = _fibred(Shader(mat), board, (albedo, albedo, albedo))
    if not isinstance(colour, tuple):
        mat.node_tree.links.new(colour, bsdf.inputs["Base Color"])
    return mat


# ---------------------------------------------------------------------------------------------
# Objects


def _edges(n: int, square_m: float, margin_m: float) -> list[float]:
    """Cell boundaries [m] along one axis: margin, ``n`` squares, margin, centred on 0."""
    half = n * square_m / 2.0
    inner = [-half + i * square_m for i in range(n + 1)]
    return (
        ([-half - margin_m] if margin_m > 0 else [])
        + inner
        + ([half + margin_m] if margin_m > 0 else [])
    )


def sheet_image_material(board: BoardConfig, texels_per_square: int) -> bpy.types.Material:
    """The printed face as one image: :func:`pipeline.board.sheet_texture`, packed.

    Float texels of linear albedo (non-colour data: no transfer curve), mapped from the object
    coordinates in metres so that every square is ``texels_per_square`` texels and texel
    centres sit where the texture's map puts them; clamped at the sheet's edge. The render
    preset's ``texture_interpolation`` (Closest, Linear, Cubic, Smart) samples it: Cycles has
    no mip-maps, so below a texel a pixel its samples average the texture. An earlier sheet
    image of the file is replaced.
    """
    t = texels_per_square
    for data, name in (
        (bpy.data.images, SHEET_IMAGE_NAME),
        (bpy.data.materials, PRINT_MATERIAL_NAME),
    ):
        if name in data:
            data.remove(data[name])
    tex, _ = sheet_texture(board, t)
    hx, hy = sheet_half_extent_m(board, t)
    h, w = tex.shape
    image = bpy.data.images.new(SHEET_IMAGE_NAME, w, h, alpha=False, float_buffer=True,
                                is_data=True)  # fmt: skip
    rgba = np.repeat(tex[:, :, None], 4, axis=2)  # row 0 = -y_W = Blender's bottom row
    rgba[:, :, 3] = 1.0
    image.pixels.foreach_set(rgba.ravel())
    image.pack()
    mat = print_material(PRINT_MATERIAL_NAME, board.white_albedo, board)
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    coord = nodes.new("ShaderNodeTexCoord")
    mapping = nodes.new("ShaderNodeMapping")  # u = (x + hx) / 2hx, v = (y + hy) / 2hy
    mapping.inputs["Scale"].default_value = (0.5 / hx, 0.5 / hy, 1.0)
    mapping.inputs["Location"].default_value = (0.5, 0.5, 0.0)
    links.new(coord.outputs["Object"], mapping.inputs["Vector"])
    node = nodes.new("ShaderNodeTexImage")
    node.image = image
    node.extension = "EXTEND"
    node.interpolation = "Linear"  # the render preset sets it (blender.render.apply_preset)
    links.new(mapping.outputs["Vector"], node.inputs["Vector"])
    bsdf, s = nodes["Principled BSDF"], Shader(mat)
    links.new(_fibred(s, board, node.outputs["Color"]), bsdf.inputs["Base Color"])
    # the toner's sheen where the print is black, the paper's where it is white
    ink = s.separate(node.outputs["Color"])[0]
    lo, hi = board.black_albedo, board.white_albedo
    links.new(s.map_range(ink, lo, hi, board.toner_specular_level, board.specular_level),
              bsdf.inputs["Specular IOR Level"])  # fmt: skip
    links.new(s.map_range(ink, lo, hi, board.toner_roughness, board.roughness),
              bsdf.inputs["Roughness"])  # fmt: skip
    return mat


def board_mesh(board: BoardConfig, texels_per_square: int = 0) -> bpy.types.Mesh:
    """The printed chessboard's mesh: top face at z = 0, white margin, thin sides.

    Square (i, j), counted from the -x_W, -y_W corner, is black when ``i + j`` is even: one
    quad per square of the print's black or white, or (``texels_per_square`` > 0) one quad for
    the whole face with the printed image (:func:`sheet_image_material`; the margin is then
    rounded to whole texels).
    """
    textured = texels_per_square > 0
    if textured:
        hx, hy = sheet_half_extent_m(board, texels_per_square)
        xs, ys = [-hx, hx], [-hy, hy]
    else:
        xs = _edges(board.squares_x, board.square_m, board.margin_m)
        ys = _edges(board.squares_y, board.square_m, board.margin_m)
    if not board.flat:
        return _curved_board_mesh(board, texels_per_square, xs, ys)
    off = 1 if board.margin_m > 0 else 0
    verts = [(x, y, 0.0) for y in ys for x in xs]
    faces: list[tuple[int, ...]] = []
    material_index: list[int] = []  # 0 white, 1 black (the printed image: 2)
    nx = len(xs)
    for j in range(len(ys) - 1):
        for i in range(nx - 1):
            a = j * nx + i
            faces.append((a, a + 1, a + nx + 1, a + nx))
            si, sj = i - off, j - off
            inside = 0 <= si < board.squares_x and 0 <= sj < board.squares_y
            material_index.append(2 if textured else 1 if inside and (si + sj) % 2 == 0 else 0)
    # Sides and bottom of the sheet (the print's white).
    x0, x1, y0, y1, z0 = xs[0], xs[-1], ys[0], ys[-1], -board.thickness_m
    base = len(verts)
    box = [(x0, y0, 0.0), (x1, y0, 0.0), (x1, y1, 0.0), (x0, y1, 0.0)]
    verts += box + [(x, y, z0) for x, y, _ in box]
    faces += [(base + 4, base + 7, base + 6, base + 5)]
    faces += [
        (base + k, base + 4 + k, base + 4 + (k + 1) % 4, base + (k + 1) % 4) for k in range(4)
    ]
    material_index += [0] * 5

    mesh = bpy.data.meshes.new(BOARD_NAME)
    mesh.from_pydata(verts, [], faces)
    _board_materials(mesh, board, texels_per_square)
    for poly, index in zip(mesh.polygons, material_index):
        poly.material_index = index
    mesh.update()
    mesh[TEXELS_KEY] = texels_per_square
    return mesh


#: the curved sheet's facets [m]: its sag between vertices stays under 0.02 mm
CURVED_STEP_M = 0.0125


def _refined(edges: list[float]) -> tuple[list[float], list[int]]:
    """``edges`` with every interval cut into pieces of at most :data:`CURVED_STEP_M`, and the
    index of the interval each piece comes from."""
    out, parent = [edges[0]], []
    for k, (a, b) in enumerate(zip(edges[:-1], edges[1:])):
        n = max(1, math.ceil((b - a) / CURVED_STEP_M - 1e-9))
        out += [a + (b - a) * m / n for m in range(1, n + 1)]
        parent += [k] * n
    return out, parent


def _board_materials(mesh: bpy.types.Mesh, board: BoardConfig, texels_per_square: int) -> None:
    for name, albedo in (("print_white", board.white_albedo), ("print_black", board.black_albedo)):
        mat = bpy.data.materials.get(name)  # one material for every drawing of the board
        if mat is None:
            mat = print_material(name, albedo, board, toner=name == "print_black")
        mesh.materials.append(mat)
    if texels_per_square > 0:
        mesh.materials.append(sheet_image_material(board, texels_per_square))


def _curved_board_mesh(
    board: BoardConfig, texels_per_square: int, xs: list[float], ys: list[float]
) -> bpy.types.Mesh:
    """:func:`board_mesh` of a sheet that is not flat: its top a grid of facets of at most
    :data:`CURVED_STEP_M` on :func:`pipeline.board.board_surface_z_m` (each square's facets
    carry its material; shaded smooth), its bottom ``thickness_m`` below, sides along the edge."""
    fx, px = _refined(xs)
    fy, py = _refined(ys)
    nx, ny = len(fx), len(fy)
    gx, gy = np.meshgrid(np.array(fx), np.array(fy))
    z = board_surface_z_m(board, gx, gy)
    top = [(float(x), float(y), float(h)) for x, y, h in zip(gx.ravel(), gy.ravel(), z.ravel())]
    bottom = [(x, y, h - board.thickness_m) for x, y, h in top]
    verts = top + bottom
    nb = len(top)
    textured = texels_per_square > 0
    off = 1 if board.margin_m > 0 else 0
    faces: list[tuple[int, ...]] = []
    material_index: list[int] = []
    for j in range(ny - 1):
        for i in range(nx - 1):
            a = j * nx + i
            faces.append((a, a + 1, a + nx + 1, a + nx))
            si, sj = px[i] - off, py[j] - off
            inside = 0 <= si < board.squares_x and 0 <= sj < board.squares_y
            material_index.append(2 if textured else 1 if inside and (si + sj) % 2 == 0 else 0)
    n_top = len(faces)
    for j in range(ny - 1):
        for i in range(nx - 1):
            a = nb + j * nx + i
            faces.append((a, a + nx, a + nx + 1, a + 1))
    ring = ([i for i in range(nx)] + [j * nx + nx - 1 for j in range(1, ny)]
            + [(ny - 1) * nx + i for i in range(nx - 2, -1, -1)]
            + [j * nx for j in range(ny - 2, 0, -1)])  # fmt: skip
    for k, a in enumerate(ring):  # counter-clockwise from above: the sides face outwards
        b = ring[(k + 1) % len(ring)]
        faces.append((a, nb + a, nb + b, b))
    material_index += [0] * (len(faces) - n_top)
    mesh = bpy.data.meshes.new(BOARD_NAME)
    mesh.from_pydata(verts, [], faces)
    _board_materials(mesh, board, texels_per_square)
    for poly, index in zip(mesh.polygons, material_index):
        poly.material_index = index
    sharp = mesh.attributes.new("sharp_face", "BOOLEAN", "FACE")
    sharp.data.foreach_set("value", [k >= n_top for k in range(len(faces))])
    mesh.update()
    mesh[TEXELS_KEY] = texels_per_square
    return mesh


def build_board(board: BoardConfig) -> bpy.types.Object:
    """The board object (the mesh board of :func:`board_mesh`), linked to the scene."""
    obj = bpy.data.objects.new(BOARD_NAME, board_mesh(board))
    bpy.context.scene.collection.objects.link(obj)
    return obj


#: the backings' looks: the face's and the edge's linear albedo (RGB), the face's fibre or
#: grain contrast; foam board: white paper liners on a polystyrene core (the edge whiter); kraft
#: cardboard: brown liners, its corrugated edge darker (the flutes' shade)
BACKING_LOOKS: dict[str, tuple[tuple[float, float, float], tuple[float, float, float], float]] = {
    "foam_board": ((0.78, 0.78, 0.76), (0.88, 0.88, 0.87), 0.02),
    "cardboard": ((0.36, 0.22, 0.11), (0.24, 0.15, 0.07), 0.10),
}
#: the backing's top lies this far under the sheet's bottom (no coincident faces) [m]
BACKING_GAP_M = 1.0e-5


def _backing_material(name: str, albedo: tuple[float, float, float], grain: float,
                      roughness: float) -> bpy.types.Material:  # fmt: skip
    """A matte material of ``albedo`` whose brightness varies by ``grain`` (RMS-like, a
    fibre noise of 1-5 mm) over the surface."""
    mat, bsdf = bsdf_material(name, roughness)
    bsdf.inputs["Specular IOR Level"].default_value = 0.3
    s = Shader(mat)
    n = s.noise(s.coords("Object"), 250.0, 3.0, 0.6, "3D")
    factor = s.math("ADD", s.math("MULTIPLY", s.math("SUBTRACT", n, 0.5), 4.0 * grain), 1.0)
    s.links.new(s.mix(albedo, factor, 1.0, "MULTIPLY"), bsdf.inputs["Base Color"])
    return mat


def build_backing(board: BoardConfig) -> bpy.types.Object | None:
    """The board the sheet lies on (``board.backing``; None for ``none``): a flat slab of
    :func:`pipeline.board.footprint_half_sides_m`, its top just under the sheet's bottom
    (``-thickness_m``), ``backing_thickness_m`` thick; its faces one material, its edge
    another (:data:`BACKING_LOOKS`)."""
    if board.backing == "none":
        return None
    face, edge, grain = BACKING_LOOKS[board.backing]
    hx, hy = footprint_half_sides_m(board)
    top, bottom = -board.thickness_m - BACKING_GAP_M, -board.stack_m
    corners = [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)]
    verts = [(x, y, top) for x, y in corners] + [(x, y, bottom) for x, y in corners]
    faces = [(0, 1, 2, 3), (4, 7, 6, 5)] + [(k, 4 + k, 4 + (k + 1) % 4, (k + 1) % 4)
                                            for k in range(4)]  # fmt: skip
    mesh = bpy.data.meshes.new(BACKING_NAME)
    mesh.from_pydata(verts, [], faces)
    mesh.materials.append(_backing_material(f"{board.backing}_face", face, grain, 0.85))
    mesh.materials.append(_backing_material(f"{board.backing}_edge", edge, 0.5 * grain, 0.9))
    for poly in mesh.polygons:
        poly.material_index = 0 if poly.index < 2 else 1
    mesh.update()
    obj = bpy.data.objects.new(BACKING_NAME, mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def draw_board(scene: bpy.types.Scene, board: BoardConfig, texels_per_square: int) -> None:
    """Draw the board of an opened world as mesh squares (0) or as an image of
    ``texels_per_square`` texels a square: a render preset's ``board_texels_per_square``.

    The world file always holds the mesh board; the image is made here, in memory (a 64-texel
    sheet is 5 MB of float texels).
    """
    obj = scene.objects.get(BOARD_NAME)
    if obj is None or obj.type != "MESH":
        raise InputError(f"the world has no board object {BOARD_NAME!r}")
    if obj.data.get(TEXELS_KEY, 0) == texels_per_square:
        return
    old = obj.data
    obj.data = board_mesh(board, texels_per_square)
    bpy.data.meshes.remove(old)


def _square_plane(
    name: str, side_m: float, z_m: float, material: bpy.types.Material
) -> bpy.types.Object:
    """An unlinked horizontal square of side ``side_m`` at height ``z_m``, centred on the origin."""
    h = side_m / 2.0
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata([(-h, -h, z_m), (h, -h, z_m), (h, h, z_m), (-h, h, z_m)], [], [(0, 1, 2, 3)])
    mesh.materials.append(material)
    mesh.update()
    return bpy.data.objects.new(name, mesh)


def sun_direction_W(world: WorldConfig) -> tuple[float, float, float]:
    """Unit vector from the ground towards the sun (azimuth from +x_W towards +y_W)."""
    el, az = math.radians(world.sun_elevation_deg), math.radians(world.sun_azimuth_deg)
    return (math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el))


#: an indoor LED panel's size [m] (a 1200 x 300 mm troffer)
PANEL_SIZE_M = (1.2, 0.3)
PANEL_NAME = "panel"


def build_indoor_lights(world: WorldConfig) -> None:
    """A hall's ceiling (``world.lighting: indoor``): a square grid of rectangular LED panels
    ``indoor_ceiling_m`` up, every ``indoor_panel_spacing_m``, facing down, and the hall's
    bounce light as a uniform grey background of ``indoor_ambient`` of their light.

    The grid reaches ``detail_radius_m + 2 · indoor_ceiling_m`` out. An unbounded ceiling of
    panels of power P every s metres lights the floor with E = P / s² (all of its flux lands on
    it); a ceiling of half-width W seen from under its centre gives sin²(atan(W / h)) of that,
    so each panel's power is ``indoor_irradiance_W_m2 · s² / sin²(atan(W / h))``: the floor
    under the board gets ``indoor_irradiance_W_m2`` (tests/test_ground.py measures it).
    """
    s, h = world.indoor_panel_spacing_m, world.indoor_ceiling_m
    n = int(math.ceil((world.detail_radius_m + 2.0 * h) / s))
    reach = math.atan((n * s + s / 2.0) / h)
    power = world.indoor_irradiance_W_m2 * s * s / math.sin(reach) ** 2
    for i in range(-n, n + 1):
        for j in range(-n, n + 1):
            light = bpy.data.lights.new(f"{PANEL_NAME} {i} {j}", type="AREA")
            light.shape, light.size, light.size_y = "RECTANGLE", *PANEL_SIZE_M
            light.energy = power
            obj = bpy.data.objects.new(light.name, light)
            obj.location = (i * s, j * s, h)  # an area light shines along its local -z: down
            bpy.context.scene.collection.objects.link(obj)
    hall = bpy.data.worlds.new("hall")
    tree = hall.node_tree
    tree.nodes.clear()
    out, bg = tree.nodes.new("ShaderNodeOutputWorld"), tree.nodes.new("ShaderNodeBackground")
    radiance = world.indoor_ambient * world.indoor_irradiance_W_m2 / math.pi
    bg.inputs["Color"].default_value = (radiance, radiance, radiance, 1.0)
    bg.inputs["Strength"].default_value = 1.0
    tree.links.new(bg.outputs["Background"], out.inputs["Surface"])
    hall.cycles.sampling_method = "NONE"
    bpy.context.scene.world = hall


def build_lights(world: WorldConfig) -> bpy.types.Object | None:
    """Sun lamp (hard-ish shadows of angular diameter ``sun_angle_deg``) plus a physical sky;
    indoors, :func:`build_indoor_lights` instead (no sun: None)."""
    if world.lighting == "indoor":
        build_indoor_lights(world)
        return None
    light = bpy.data.lights.new(SUN_NAME, type="SUN")
    energy, colour = sun_lamp(world.sun_strength_W_m2, world.sun_elevation_deg, world.sun_colour)
    light.energy, light.color = energy, colour
    light.angle = math.radians(world.sun_angle_deg)
    light.use_shadow = True
    sun = bpy.data.objects.new(SUN_NAME, light)
    # A sun lamp shines along its local -z: R = Rz(az) Ry(90° - el) takes +z to the sun.
    sun.rotation_euler = (0.0, math.radians(90.0 - world.sun_elevation_deg),
                          math.radians(world.sun_azimuth_deg))  # fmt: skip
    sun.location = (0.0, 0.0, 10.0)
    bpy.context.scene.collection.objects.link(sun)

    sky_world = bpy.data.worlds.new("sky")
    tree = sky_world.node_tree
    tree.nodes.clear()
    out = tree.nodes.new("ShaderNodeOutputWorld")
    bg = tree.nodes.new("ShaderNodeBackground")
    sky = tree.nodes.new("ShaderNodeTexSky")
    sky.sky_type = "MULTIPLE_SCATTERING"
    sky.sun_disc = False  # the sun lamp provides the direct light and the shadows
    sky.sun_elevation = math.radians(world.sun_elevation_deg)
    sky.sun_rotation = sky_sun_rotation(world)
    bg.inputs["Strength"].default_value = world.sky_strength
    colour = sky.outputs["Color"]
    if world.cloud_cover > 0.0:  # clouds grey the sky: towards its own luminance, by the cover
        grey = tree.nodes.new("ShaderNodeRGBToBW")
        tree.links.new(colour, grey.inputs["Color"])
        mix = tree.nodes.new("ShaderNodeMix")
        mix.data_type = "RGBA"
        mix.inputs["Factor"].default_value = world.cloud_cover
        tree.links.new(colour, rgba_input(mix, "A"))
        tree.links.new(grey.outputs["Val"], rgba_input(mix, "B"))
        colour = rgba_output(mix)
    tree.links.new(colour, bg.inputs["Color"])
    tree.links.new(bg.outputs["Background"], out.inputs["Surface"])
    # The sky is dim and smooth next to the sun lamp: BSDF sampling alone finds it with no
    # measurable extra noise, and skipping its importance map saves about 15 % of a frame.
    sky_world.cycles.sampling_method = "NONE"
    if world.sky_model == "physical":
        _mean_sky_light(sky_world, bg, colour)
    if world.sky_model == "uniform":
        radiance = sky_mean_radiance(sky_world)
        for node in [n for n in tree.nodes if n not in (out, bg)]:  # the sky and its greying
            tree.nodes.remove(node)
        bg.inputs["Color"].default_value = (*radiance, 1.0)
        bg.inputs["Strength"].default_value = 1.0
        sky_world[SKY_RADIANCE_KEY] = list(radiance)
    bpy.context.scene.world = sky_world
    return sun


#: the world's node whose value turns the sky's mean diffuse light on (1) or off (0), and the
#: node whose colour A is that mean (set by the first :func:`set_sky_light` that asks for it)
SKY_LIGHT_NODE = "sky light: mean"
SKY_MEAN_NODE = "sky light: the mean radiance"


def _mean_sky_light(sky_world: bpy.types.World, bg: bpy.types.Node, sky: Socket) -> None:
    """A switch that lets diffuse rays see the sky's cosine-weighted mean radiance, camera and
    glossy rays the sky ``sky`` itself; off as built (:func:`set_sky_light`: a preset's
    ``sky_light``).

    A diffuse bounce samples its cosine-weighted lobe, so a sky of one radiance lights an open
    horizontal face with no noise at all; the physical sky's variation over the hemisphere was
    half of a one-sample `paper` frame's corner noise (0.016 against 0.008 px;
    docs/rendering.md "Sky"). What the mean loses is the sky's direction on tilted faces and in
    partial shade.
    """
    tree = sky_world.node_tree
    path = tree.nodes.new("ShaderNodeLightPath")
    on = tree.nodes.new("ShaderNodeValue")
    on.name = on.label = SKY_LIGHT_NODE
    on.outputs[0].default_value = 0.0
    off = tree.nodes.new("ShaderNodeMath")
    off.operation = "SUBTRACT"
    off.inputs[0].default_value = 1.0
    tree.links.new(on.outputs[0], off.inputs[1])
    sky_seen = off.outputs["Value"]  # max(camera ray, glossy ray, 1 - on): 1 = the sky itself
    for ray in ("Is Camera Ray", "Is Glossy Ray"):
        m = tree.nodes.new("ShaderNodeMath")
        m.operation = "MAXIMUM"
        tree.links.new(path.outputs[ray], m.inputs[0])
        tree.links.new(sky_seen, m.inputs[1])
        sky_seen = m.outputs["Value"]
    mix = tree.nodes.new("ShaderNodeMix")
    mix.name = SKY_MEAN_NODE
    mix.data_type = "RGBA"
    tree.links.new(sky_seen, mix.inputs["Factor"])
    tree.links.new(sky, rgba_input(mix, "B"))
    tree.links.new(rgba_output(mix), bg.inputs["Color"])


def set_sky_light(scene: bpy.types.Scene, mode: str) -> None:
    """The physical sky's diffuse light: ``mean`` or ``sampled`` (:func:`_mean_sky_light`); a
    world without the switch (the uniform sky, the hall) is left as it is.

    The mean is measured the first time it is asked for, by the probe
    (:func:`sky_mean_radiance`) on the sky itself, and kept in ``SKY_RADIANCE_KEY``: the same
    irradiance on the open board. A world that never renders with it pays no probe.
    """
    world = scene.world
    nodes = world.node_tree.nodes if world is not None else None
    if nodes is None or SKY_LIGHT_NODE not in nodes:
        return
    switch = nodes[SKY_LIGHT_NODE].outputs[0]
    if mode == "mean" and SKY_RADIANCE_KEY not in world:
        switch.default_value = 0.0  # the probe sees the sky itself
        mean = sky_mean_radiance(world)
        bg = next(n for n in nodes if n.type == "BACKGROUND")
        strength = bg.inputs["Strength"].default_value
        rgba_input(nodes[SKY_MEAN_NODE], "A").default_value = (*(m / strength for m in mean), 1.0)
        world[SKY_RADIANCE_KEY] = list(mean)
    switch.default_value = 1.0 if mode == "mean" else 0.0


def build_clouds(world: WorldConfig) -> bpy.types.Object | None:
    """The clouds' shadows (``world.cloud_cover`` > 0): a plane ``CLOUD_HEIGHT_M`` up that only
    shadow rays see, stopping ``cloud_opacity`` of the light under each cloud of
    :func:`pipeline.board.cloud_mask` (a mix of a transparent and an opaque BSDF). The sky
    lights the ground through diffuse rays, which do not see it: a cloud's shadow is the sun's.
    The renderer moves it by ``cloud_velocity_m_s`` × the frame's time (``velocity_m_s``)."""
    if world.cloud_cover <= 0.0:
        return None
    mask, side = cloud_mask(world)
    image = bpy.data.images.new("cloud_mask", mask.shape[1], mask.shape[0], alpha=False,
                                float_buffer=True, is_data=True)  # fmt: skip
    rgba = np.repeat(mask[:, :, None], 4, axis=2)
    rgba[:, :, 3] = 1.0
    image.pixels.foreach_set(rgba.ravel())
    image.pack()
    mat = bpy.data.materials.new("clouds")
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    nodes.clear()
    out = nodes.new("ShaderNodeOutputMaterial")
    coord, mapping = nodes.new("ShaderNodeTexCoord"), nodes.new("ShaderNodeMapping")
    mapping.inputs["Scale"].default_value = (1.0 / side, 1.0 / side, 1.0)
    links.new(coord.outputs["Object"], mapping.inputs["Vector"])
    tex = nodes.new("ShaderNodeTexImage")
    tex.image, tex.extension, tex.interpolation = image, "REPEAT", "Linear"
    links.new(mapping.outputs["Vector"], tex.inputs["Vector"])
    opacity = nodes.new("ShaderNodeMath")
    opacity.operation, opacity.inputs[1].default_value = "MULTIPLY", world.cloud_opacity
    links.new(tex.outputs["Color"], opacity.inputs[0])
    mix = nodes.new("ShaderNodeMixShader")
    links.new(opacity.outputs["Value"], mix.inputs["Fac"])
    links.new(nodes.new("ShaderNodeBsdfTransparent").outputs["BSDF"], mix.inputs[1])
    links.new(nodes.new("ShaderNodeBsdfDiffuse").outputs["BSDF"], mix.inputs[2])
    links.new(mix.outputs["Shader"], out.inputs["Surface"])
    # wide enough for every shadow ray from the ground to cross it (sun down to 5°)
    reach = CLOUD_HEIGHT_M / math.tan(math.radians(max(world.sun_elevation_deg, 5.0)))
    obj = _square_plane(CLOUDS_NAME, world.ground_size_m + 2.0 * reach + side, 0.0, mat)
    obj.location = (0.0, 0.0, CLOUD_HEIGHT_M)
    for ray in ("camera", "diffuse", "glossy", "transmission", "volume_scatter"):
        setattr(obj, f"visible_{ray}", False)
    obj["velocity_m_s"] = list(world.cloud_velocity_m_s)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def sky_mean_radiance(sky_world: bpy.types.World, seed: int = 0) -> tuple[float, float, float]:
    """Cosine-weighted mean radiance ``E/π`` (linear RGB, W m⁻² sr⁻¹) of a world, by Cycles.

    A probe scene renders a white Lambertian plane (albedo 1, infinite for the sky) lit by the
    world alone: its radiance is the sky irradiance ``E`` over π, which is the radiance of the
    uniform sky giving every open horizontal surface the same light. 16 pixels × 1024 samples
    of the plane's cosine-weighted BSDF sampling: the estimate's noise is 2 × 10⁻⁵ (relative,
    over seeds), and it agrees with the world's importance-sampled estimate to 4 × 10⁻⁵, whose
    map costs 1.3 s to build (the probe: 0.4 s).
    """
    scene = bpy.data.scenes.new("sky_probe")
    mat, bsdf = bsdf_material("probe_white", 0.0, "ShaderNodeBsdfDiffuse")
    bsdf.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    plane = _square_plane("probe_plane", 2.0e4, 0.0, mat)
    mesh = plane.data
    cam_data = bpy.data.cameras.new("probe_cam")
    cam_data.type, cam_data.ortho_scale = "ORTHO", 1.0
    cam = bpy.data.objects.new("probe_cam", cam_data)
    cam.location = (0.0, 0.0, 1.0)  # identity rotation: looking down -z
    for obj in (plane, cam):
        scene.collection.objects.link(obj)
    scene.camera, scene.world = cam, sky_world
    r, c = scene.render, scene.cycles
    r.engine, c.device = "CYCLES", "CPU"
    r.resolution_x = r.resolution_y = 4
    r.resolution_percentage = 100
    c.samples, c.use_adaptive_sampling, c.use_denoising, c.seed = 1024, False, False, seed
    c.max_bounces = c.diffuse_bounces = 1
    path = Path(bpy.app.tempdir) / f"sky-probe-{os.getpid()}.exr"
    s = r.image_settings
    s.media_type, s.file_format, s.color_depth = "IMAGE", "OPEN_EXR", "32"
    scene.view_settings.view_transform = "Raw"  # the scene-linear values
    try:
        with native_output_silenced():
            bpy.ops.render.render(write_still=False, scene=scene.name)
            bpy.data.images["Render Result"].save_render(filepath=str(path), scene=scene)
        image = bpy.data.images.load(str(path))
        px = list(image.pixels)
        bpy.data.images.remove(image)
    finally:
        path.unlink(missing_ok=True)
        for obj in (plane, cam):
            bpy.data.objects.remove(obj)
        bpy.data.meshes.remove(mesh)
        bpy.data.cameras.remove(cam_data)
        bpy.data.materials.remove(mat)
        bpy.data.scenes.remove(scene)
    n = len(px) // 4
    return tuple(sum(px[k::4]) / n for k in range(3))  # type: ignore[return-value]


def sky_sun_rotation(world: WorldConfig) -> float:
    """Sky texture ``sun_rotation`` [rad] for the configured sun azimuth.

    Blender's sky texture places the sun at direction ``(sin r cos e, cos r cos e, sin e)`` for
    rotation ``r``, i.e. ``r`` is measured from +y towards +x; our azimuth is measured from +x
    towards +y, so ``r = π/2 - azimuth`` (checked by rendering the sun disc on bpy 5.0.1).
    """
    return math.pi / 2.0 - math.radians(world.sun_azimuth_deg)


def build_camera(camera: CameraConfig) -> bpy.types.Object:
    """The camera object (the renderer poses it per frame and re-applies the run's intrinsics)."""
    data = bpy.data.cameras.new(CAMERA_NAME)
    data.sensor_fit = "HORIZONTAL"
    data.sensor_width = camera.sensor_width_mm
    data.sensor_height = camera.sensor_height_mm
    data.lens = camera.focal_length_mm
    data.clip_start = camera.clip_start_m
    data.clip_end = camera.clip_end_m
    obj = bpy.data.objects.new(CAMERA_NAME, data)
    obj.location = (0.0, 0.0, 3.0)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.scene.camera = obj
    return obj


def build_world(cfg: Config) -> bpy.types.Scene:
    """Reset Blender to an empty file and build the world of ``cfg`` into it."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.name = "world"
    scene.unit_settings.system = "METRIC"
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.view_settings.view_transform = "Standard"
    build_board(cfg.board)
    build_backing(cfg.board)
    build_ground(cfg.world, cfg.board)
    build_lights(cfg.world)
    build_clouds(cfg.world)
    build_camera(cfg.camera)
    scene[BUILD_KEY] = json.dumps(build_record(cfg), sort_keys=True)
    return scene


def save_world(path: Path) -> None:
    """Save the current file to ``path`` atomically (compressed, no ``.blend1`` backup)."""
    path = Path(path)
    tmp = path.with_name(f".tmp-{os.getpid()}-{path.name}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        bpy.context.preferences.filepaths.save_version = 0
        with native_output_silenced():
            bpy.ops.wm.save_as_mainfile(filepath=str(tmp), compress=True, relative_remap=False)
        os.replace(tmp, path)
    except (OSError, RuntimeError) as e:
        raise OutputError(f"{path}: cannot write the scene: {e}") from None
    finally:
        if tmp.exists():
            tmp.unlink()


def open_world(path: Path) -> bpy.types.Scene:
    """Open a world ``.blend`` (InputError if it is missing, corrupt or not built here)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: scene file not found (run `make scene`)")
    try:
        with native_output_silenced(stderr=True):
            bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False)
    except RuntimeError as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else "unreadable"
        raise InputError(f"{path}: cannot open the scene ({first})") from None
    scene = bpy.context.scene
    read_build_record(scene)
    return scene


# ---------------------------------------------------------------------------------------------
# Command line


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m blender.scene``: build the world from the config and save it."""
    p = OneLineParser(prog="python -m blender.scene", description=__doc__.splitlines()[0])
    p.add_argument("--config", type=Path, help="YAML file overlaying configs/default.yaml")
    p.add_argument("--out", type=Path, default=DEFAULT_SCENE, help="the .blend to write")
    args = p.parse_args(argv)

    def work() -> int:
        cfg = load_config(args.config)
        build_world(cfg)
        save_world(args.out)
        print(f"wrote {args.out}")
        return 0

    return run_user_errors(work)


if __name__ == "__main__":
    sys.exit(main())
