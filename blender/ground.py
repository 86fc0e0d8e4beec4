"""The ground and what lies on it: five surfaces, grass with 3-D tufts, clutter and a kerb.

Everything is procedural and seeded (nothing is downloaded or packed), built by
``blender/scene.py`` into the world's ``.blend``:

- :func:`ground_material`: the surface ``world.ground_texture`` at physical scale in metres
  (asphalt; concrete slabs of 1.5 m with saw-cut joints; soil under a lawn; loose gravel of
  1-2 cm stones; an indoor floor of 60 cm tiles with grout), each with micro-relief (a bump
  from the same fields that colour it) and, by ``world.ground_wear``, macro variation: stains,
  rectangular patches of repair and cracks (in colour, not in the bump); a painted line
  ``world.ground_marking_offset_m`` off the board. ``world.ground_seed`` shifts every pattern.
- :func:`build_grass`: on grass ground, ``world.grass_tufts_m2`` tufts of curved blades a
  square metre (geometry nodes: points distributed on an emitter with the sheet cut out,
  one of three tuft meshes instanced on each), within ``world.detail_radius_m``.
- :func:`build_clutter`: the objects of :func:`pipeline.clutter.clutter_layout` (stones,
  leaves, twigs, cardboard boxes, traffic cones) and the kerb; they have height, cast
  shadows and are in the depth pass.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import bmesh
import bpy
import numpy as np
from mathutils import Matrix, Vector

from blender.nodes import RGB, Shader, Socket, bsdf_material
from pipeline.board import board_surface_z_m, footprint_half_sides_m
from pipeline.clutter import STONE_VARIANTS, ClutterItem, clutter_layout
from pipeline.config import CURB_SIZE_M, BoardConfig, WorldConfig

GROUND_NAME = "ground"
GRASS_NAME = "grass"
CURB_NAME = "kerb"
CLUTTER_COLLECTION = "clutter"
TUFT_COLLECTION = "grass tufts"
#: painted line's width [m] (a road's edge line; the floor's tape is the same)
MARKING_WIDTH_M = 0.10
#: the grass emitter's cell [m] (its faces: the sheet's edges are cell edges)
GRASS_CELL_M = 0.5


@dataclass(frozen=True)
class GroundLook:
    """Palette and scales [1/m] of one procedural ground texture (linear RGB colours)."""

    dark: RGB
    light: RGB
    speckle: RGB
    macro_scale: float  # large stains and tone variation
    grain_scale: float  # fine grain
    speckle_scale: float  # aggregate stones / grass blades
    speckle_amount: float  # 0..1, share of the surface the speckles cover
    bump_strength: float
    paint: RGB = (0.62, 0.62, 0.60)  # the painted line's colour
    joints_m: float = 0.0  # slab or tile side [m] (0: none)
    joint_width_m: float = 0.0


GROUND_LOOKS: dict[str, GroundLook] = {
    "asphalt": GroundLook((0.035, 0.035, 0.037), (0.11, 0.105, 0.10), (0.24, 0.23, 0.21),
                          0.15, 45.0, 100.0, 0.015, 0.35),
    "concrete": GroundLook((0.25, 0.24, 0.22), (0.45, 0.44, 0.41), (0.18, 0.17, 0.16),
                           0.2, 30.0, 90.0, 0.10, 0.15, joints_m=1.5, joint_width_m=0.008),
    # green thatch and soil under the tufts of build_grass
    "grass": GroundLook((0.035, 0.06, 0.015), (0.09, 0.15, 0.035), (0.15, 0.13, 0.06),
                        0.25, 25.0, 180.0, 0.25, 0.5),
    # grey-beige river gravel: stones of about 1.4 cm (the Voronoi cells below)
    "gravel": GroundLook((0.12, 0.115, 0.10), (0.46, 0.43, 0.38), (0.58, 0.55, 0.50),
                         0.3, 60.0, 70.0, 0.0, 0.9),
    # light grey vinyl tiles of 60 cm with dark grout; yellow floor tape
    "floor": GroundLook((0.38, 0.38, 0.37), (0.50, 0.50, 0.48), (0.30, 0.30, 0.29),
                        0.4, 12.0, 220.0, 0.04, 0.05, paint=(0.60, 0.42, 0.03),
                        joints_m=0.6, joint_width_m=0.004),
}  # fmt: skip
#: the surfaces a painted line is drawn on (not on grass or gravel)
MARKED_GROUNDS = ("asphalt", "concrete", "floor")


def _seed_offset(seed: int, salt: int) -> tuple[float, float, float]:
    """A seeded shift [m] of a texture's coordinates (kept under 40 m: float32 shaders)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, salt]))
    x, y = rng.uniform(0.0, 40.0, 2)
    return (float(x), float(y), 0.0)


def ground_material(world: WorldConfig) -> bpy.types.Material:
    """The ground's material: tone, speckles, joints, wear, marking and micro-relief.

    Coordinates are object coordinates in metres scaled by ``world.ground_texture_scale`` and
    shifted by ``world.ground_seed``; the textures are 2-D (the ground is a plane) and the BSDF
    a rough diffuse (Oren-Nayar) one: none of these surfaces has a visible specular lobe from
    above, and the Principled BSDF cost about 15 % of a frame (docs/rendering.md).
    """
    look = GROUND_LOOKS[world.ground_texture]
    mat, bsdf = bsdf_material("ground", world.ground_roughness, "ShaderNodeBsdfDiffuse")
    s = Shader(mat)
    uv = s.coords("Object", world.ground_texture_scale, _seed_offset(world.ground_seed, 0x6D))
    # Octaves finer than ~1 mm are below a pixel even at 1080p from 3 m: they would only cost.
    macro = s.noise(uv, look.macro_scale, 3.0, 0.55)
    grain = s.noise(uv, look.grain_scale, 5.0, 0.65)
    tone = s.mix(look.dark, look.light, grain)
    colour = s.mix(tone, look.dark, s.math("MULTIPLY", macro, 0.6))
    height = grain
    if world.ground_texture == "gravel":
        colour, height = _gravel(s, uv, look, colour)
    elif world.ground_texture == "asphalt":
        colour = _aggregate(s, uv, look, colour)
    elif look.speckle_amount > 0.0:  # the brightest cells of a Voronoi pattern
        pick, shade, _ = s.separate(s.voronoi(uv, look.speckle_scale).outputs["Color"])
        lo = 1.0 - look.speckle_amount
        speckle = s.mix(look.light, look.speckle, shade)  # each stone a tone of its own
        colour = s.mix(colour, speckle, s.band(pick, lo, min(1.0, lo + 0.05)))
    if look.joints_m > 0.0:
        colour, height = _joints(s, uv, look, colour, height)
    if world.ground_wear > 0.0:
        colour, height = _wear(s, uv, world, colour, height)
    if world.ground_marking_offset_m > 0.0 and world.ground_texture in MARKED_GROUNDS:
        colour = _marking(s, uv, world, look, colour)
    s.links.new(colour, bsdf.inputs["Color"])
    s.links.new(s.bump(height, look.bump_strength, 0.002), bsdf.inputs["Normal"])
    return mat


def _gravel(s: Shader, uv: Socket, look: GroundLook, colour: Socket) -> tuple[Socket, Socket]:
    """Loose stones: each Voronoi cell a dome of its own tone, dark in the gaps between."""
    stones = s.voronoi(uv, look.speckle_scale)
    d = stones.outputs["Distance"]  # 0 at a stone's centre, about 0.5 at its edge
    tint = s.separate(stones.outputs["Color"])[0]
    stone = s.ramp(tint, [(0.0, (0.16, 0.15, 0.13)), (0.35, look.light), (0.7, (0.30, 0.26, 0.21)),
                          (1.0, look.speckle)])  # fmt: skip
    stone = s.mix(stone, s.mix(colour, (1.0, 1.0, 1.0), 0.5), 0.3, "MULTIPLY")
    gap = s.band(d, 0.4, 0.6)
    return s.mix(stone, look.dark, gap), s.math("SUBTRACT", 1.0, s.band(d, 0.0, 0.55))


def _aggregate(s: Shader, uv: Socket, look: GroundLook, colour: Socket) -> Socket:
    """Worn asphalt: packed aggregate stones of their own grey, the dark binder between them.

    One Voronoi evaluation (``look.speckle_scale``: 1 cm between stones) gives both: each
    cell's stone is the part of the cell within 0.55-0.85 of the spacing of its site (drawn
    per cell), so most stones are their cell's polygon with rounded corners, touching their
    neighbours, and the binder (``colour`` at 66 %) fills the gaps where three meet; their
    grey runs from ``look.dark`` x 1.7 to ``look.light`` x 1.2, and ``look.speckle_amount``
    (1.5 %) of them are light stones of ``look.speckle`` (quartz, limestone). The
    palette keeps the surface's mean albedo at ``GROUND_MEAN_ALBEDO`` (0.065, measured).
    Before 2026-12-25 (evening) the aggregate was sparse bright cells on the binder: a terrazzo.
    """
    stones = s.voronoi(uv, look.speckle_scale)
    size, shade, pick = s.separate(stones.outputs["Color"])
    radius = s.map_range(size, 0.0, 1.0, 0.55, 0.85)  # of the spacing
    ratio = s.math("DIVIDE", stones.outputs["Distance"], radius)
    stone = s.band(ratio, 1.0, 0.85)  # 1 inside the stone, a soft rim of 15 % of its radius
    dark = tuple(1.7 * c for c in look.dark)
    light = tuple(1.2 * c for c in look.light)
    grey = s.mix(dark, light, shade)
    lo = 1.0 - look.speckle_amount
    light_stone = s.band(pick, lo, lo + 0.002)
    grey = s.mix(grey, look.speckle, light_stone)
    binder = s.mix(colour, (0.66, 0.66, 0.66), 1.0, "MULTIPLY")
    return s.mix(binder, grey, stone)


def _joints(s: Shader, uv: Socket, look: GroundLook, colour: Socket,
            height: Socket) -> tuple[Socket, Socket]:  # fmt: skip
    """Slabs or tiles of ``look.joints_m``: a tone of their own (±12 %) and dark joints."""
    brick = s.nodes.new("ShaderNodeTexBrick")
    brick.offset, brick.squash = 0.0, 1.0
    s.links.new(uv, brick.inputs["Vector"])
    for name, value in (("Scale", 1.0), ("Mortar Size", look.joint_width_m),
                        ("Mortar Smooth", 0.3), ("Bias", 0.0), ("Brick Width", look.joints_m),
                        ("Row Height", look.joints_m)):  # fmt: skip
        brick.inputs[name].default_value = value
    brick.inputs["Color1"].default_value = (0.88, 0.88, 0.88, 1.0)
    brick.inputs["Color2"].default_value = (1.12, 1.12, 1.12, 1.0)
    brick.inputs["Mortar"].default_value = (0.25, 0.25, 0.25, 1.0)
    joint = brick.outputs["Fac"]  # 1 in a joint
    colour = s.mix(colour, brick.outputs["Color"], 1.0, "MULTIPLY")
    return colour, s.math("SUBTRACT", height, s.math("MULTIPLY", joint, 3.0))


def _wear(s: Shader, uv: Socket, world: WorldConfig, colour: Socket,
          height: Socket) -> tuple[Socket, Socket]:  # fmt: skip
    """Stains, patches of repair and cracks, more of each with ``world.ground_wear``."""
    wear = world.ground_wear
    # stains: dark blobs of a metre or two (oil on asphalt, damp on concrete, scuffs indoors)
    stain = s.band(s.noise(uv, 0.4, 4.0, 0.6), 0.62 - 0.1 * wear, 0.7)
    colour = s.mix(colour, (0.5, 0.5, 0.5), s.math("MULTIPLY", stain, wear), "MULTIPLY")
    # patches: rectangles of about 2.6 x 1.7 m, a fifth of them at full wear, 15 % darker
    patches = s.nodes.new("ShaderNodeTexBrick")
    patches.offset = 0.5
    s.links.new(uv, patches.inputs["Vector"])
    for name, value in (("Scale", 1.0), ("Mortar Size", 0.0), ("Bias", 0.0),
                        ("Brick Width", 2.6), ("Row Height", 1.7)):  # fmt: skip
        patches.inputs[name].default_value = value
    patches.inputs["Color1"].default_value = (0.0, 0.0, 0.0, 1.0)
    patches.inputs["Color2"].default_value = (1.0, 1.0, 1.0, 1.0)
    pick = s.separate(patches.outputs["Color"])[0]
    patch = s.band(pick, 1.0 - 0.2 * wear, 1.0 - 0.2 * wear + 0.002)
    colour = s.mix(colour, (0.85, 0.85, 0.85), patch, "MULTIPLY")
    if world.ground_texture in ("grass", "gravel", "floor"):
        return colour, height
    # cracks: the edges of a noise-warped Voronoi pattern of 1.2 m cells, a few mm wide, where
    # a slow mask lets them through
    warp = s.nodes.new("ShaderNodeVectorMath")
    warp.operation = "MULTIPLY_ADD"
    noise = s.nodes.new("ShaderNodeTexNoise")
    noise.noise_dimensions = "2D"
    noise.inputs["Scale"].default_value = 1.5
    s.links.new(uv, noise.inputs["Vector"])
    s.links.new(noise.outputs["Color"], warp.inputs[0])
    warp.inputs[1].default_value = (0.25, 0.25, 0.0)
    s.links.new(uv, warp.inputs[2])
    edges = s.voronoi(warp.outputs["Vector"], 0.8, "DISTANCE_TO_EDGE")
    # a crack's half-width, 1.5-8 mm (of the 1.25 m cells), changes along it with the warp
    width = s.map_range(noise.outputs["Fac"], 0.3, 0.7, 0.0012, 0.0065)
    line = s.band(s.math("DIVIDE", edges.outputs["Distance"], width), 1.0, 0.0)
    mask = s.band(s.noise(uv, 0.25, 2.0, 0.5), 0.62 - 0.15 * wear, 0.66 - 0.15 * wear)
    crack = s.math("MULTIPLY", line, mask)
    # colour only: in the bump, which samples its height three more times, the cracks cost a
    # fifth of a 1080p frame and changed its pixels by 0.6 grey levels on average (2026-12-25)
    return s.mix(colour, (0.015, 0.015, 0.015), crack), height


def _marking(s: Shader, uv: Socket, world: WorldConfig, look: GroundLook,
             colour: Socket) -> Socket:  # fmt: skip
    """A painted line along x_W at y_W = -offset, worn in patches by ``world.ground_wear``."""
    _, y, _ = s.separate(s.coords("Object"))
    off = s.math("ABSOLUTE", s.math("ADD", y, world.ground_marking_offset_m))
    half = MARKING_WIDTH_M / 2.0
    line = s.band(off, half + 0.002, half - 0.002)
    worn = s.band(s.noise(uv, 9.0, 3.0, 0.6), 0.75 - 0.35 * world.ground_wear, 0.8)
    paint = s.math("MULTIPLY", line, s.math("SUBTRACT", 1.0, worn))
    return s.mix(colour, look.paint, paint)


def build_ground(world: WorldConfig, board: BoardConfig) -> bpy.types.Object:
    """The ground plane (side ``ground_size_m``, top ``ground_offset_m`` below z = 0) and, on
    it, the grass, the clutter and the kerb of ``world``."""
    h, z = world.ground_size_m / 2.0, -world.ground_offset_m
    mesh = bpy.data.meshes.new(GROUND_NAME)
    mesh.from_pydata([(-h, -h, z), (h, -h, z), (h, h, z), (-h, h, z)], [], [(0, 1, 2, 3)])
    mesh.materials.append(ground_material(world))
    mesh.update()
    obj = bpy.data.objects.new(GROUND_NAME, mesh)
    bpy.context.scene.collection.objects.link(obj)
    build_grass(world, board)
    build_clutter(world, board)
    return obj


# ---------------------------------------------------------------------------------------------
# Grass


def _tuft_mesh(name: str, rng: np.random.Generator) -> bpy.types.Mesh:
    """A tuft of 12-19 blades [m]: tapered strips of four segments, leaning out and curving."""
    verts: list[tuple[float, float, float]] = []
    faces: list[tuple[int, ...]] = []
    for _ in range(int(rng.integers(12, 20))):
        a = rng.uniform(0.0, 2.0 * math.pi)
        out = np.array([math.cos(a), math.sin(a), 0.0])
        side = np.array([-math.sin(a), math.cos(a), 0.0])
        base = out * rng.uniform(0.0, 0.025)
        h, w, lean = rng.uniform(0.035, 0.09), rng.uniform(0.0025, 0.004), rng.uniform(0.2, 0.9)
        first = len(verts)
        for k in range(5):
            t = k / 4.0
            centre = base + out * lean * h * t**2 + np.array([0.0, 0.0, h * t * (1 - 0.25 * t**2)])
            half = w / 2.0 * (1.0 - t) ** 0.7
            for sign in (-1.0, 1.0):
                verts.append(tuple(centre + sign * half * side))
        faces += [(first + 2 * k, first + 2 * k + 1, first + 2 * k + 3, first + 2 * k + 2)
                  for k in range(4)]  # fmt: skip
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(verts, [], faces)
    mesh.shade_smooth()
    return mesh


def _grass_blade_material() -> bpy.types.Material:
    """Blades of green to straw per tuft (its instance's random), darker towards the soil."""
    mat, bsdf = bsdf_material("grass blade", 1.0, "ShaderNodeBsdfDiffuse")
    s = Shader(mat)
    green = s.ramp(s.object_info("Random"), [(0.0, (0.07, 0.17, 0.03)),
                                             (0.6, (0.12, 0.26, 0.05)),
                                             (0.9, (0.18, 0.27, 0.07)),
                                             (1.0, (0.32, 0.28, 0.13))])  # fmt: skip
    z = s.separate(s.coords("Object"))[2]
    s.links.new(s.mix(green, (0.6, 0.6, 0.6), s.band(z, 0.03, 0.0), "MULTIPLY"),
                bsdf.inputs["Color"])  # fmt: skip
    return mat


def _grass_emitter(world: WorldConfig, board: BoardConfig) -> bpy.types.Mesh:
    """Cells of ``GRASS_CELL_M`` within ``detail_radius_m``, the board's rectangle (the sheet
    or its backing) cut out exactly (its edges are cell edges), at the ground's top."""
    hx, hy = footprint_half_sides_m(board)
    r = world.detail_radius_m
    grid = np.arange(-r, r + GRASS_CELL_M / 2, GRASS_CELL_M)
    xs = np.unique(np.concatenate([grid, [-hx, hx]]))
    ys = np.unique(np.concatenate([grid, [-hy, hy]]))
    z = -world.ground_offset_m
    verts = [(float(x), float(y), z) for y in ys for x in xs]
    faces = []
    for j in range(len(ys) - 1):
        for i in range(len(xs) - 1):
            cx, cy = (xs[i] + xs[i + 1]) / 2, (ys[j] + ys[j + 1]) / 2
            if (abs(cx) < hx and abs(cy) < hy) or math.hypot(cx, cy) > r:
                continue
            a = j * len(xs) + i
            faces.append((a, a + 1, a + 1 + len(xs), a + len(xs)))
    mesh = bpy.data.meshes.new(GRASS_NAME)
    mesh.from_pydata(verts, [], faces)
    return mesh


def build_grass(world: WorldConfig, board: BoardConfig) -> bpy.types.Object | None:
    """A lawn's 3-D tufts on grass ground (module docstring); None on other grounds."""
    if world.ground_texture != "grass" or world.grass_tufts_m2 <= 0.0:
        return None
    rng = np.random.default_rng(np.random.SeedSequence([world.ground_seed, 0x6A55]))
    tufts = bpy.data.collections.new(TUFT_COLLECTION)
    blade = _grass_blade_material()
    for i in range(3):
        mesh = _tuft_mesh(f"tuft {i}", rng)
        mesh.materials.append(blade)
        obj = bpy.data.objects.new(f"tuft {i}", mesh)
        obj.location = (0.0, 0.0, -1000.0)  # instanced only: never in view itself
        tufts.objects.link(obj)
    bpy.context.scene.collection.children.link(tufts)
    bpy.context.view_layer.layer_collection.children[TUFT_COLLECTION].exclude = True

    ng = bpy.data.node_groups.new(GRASS_NAME, "GeometryNodeTree")
    ng.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    ng.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    nodes, links = ng.nodes, ng.links
    gin, gout = nodes.new("NodeGroupInput"), nodes.new("NodeGroupOutput")
    dist = nodes.new("GeometryNodeDistributePointsOnFaces")
    dist.distribute_method = "RANDOM"
    dist.inputs["Density"].default_value = world.grass_tufts_m2
    dist.inputs["Seed"].default_value = world.ground_seed
    info = nodes.new("GeometryNodeCollectionInfo")
    info.transform_space = "ORIGINAL"
    info.inputs["Collection"].default_value = tufts
    info.inputs["Separate Children"].default_value = True
    info.inputs["Reset Children"].default_value = True
    inst = nodes.new("GeometryNodeInstanceOnPoints")
    inst.inputs["Pick Instance"].default_value = True

    def random(kind: str, lo: object, hi: object, seed: int) -> bpy.types.NodeSocket:
        r = nodes.new("FunctionNodeRandomValue")
        r.data_type = kind
        r.inputs["Seed"].default_value = world.ground_seed * 7 + seed
        socket = {"INT": 2, "FLOAT": 1, "FLOAT_VECTOR": 0}[kind]
        mins = [i for i in r.inputs if i.name == "Min"]
        maxs = [i for i in r.inputs if i.name == "Max"]
        mins[socket].default_value, maxs[socket].default_value = lo, hi
        outputs = [o for o in r.outputs if o.name == "Value"]
        return outputs[socket]

    links.new(gin.outputs["Geometry"], dist.inputs["Mesh"])
    links.new(dist.outputs["Points"], inst.inputs["Points"])
    links.new(info.outputs["Instances"], inst.inputs["Instance"])
    links.new(random("INT", 0, 2, 1), inst.inputs["Instance Index"])
    links.new(random("FLOAT_VECTOR", (0.0, 0.0, 0.0), (0.0, 0.0, 2 * math.pi), 2),
              inst.inputs["Rotation"])  # fmt: skip
    links.new(random("FLOAT", 0.6, 1.4, 3), inst.inputs["Scale"])
    links.new(inst.outputs["Instances"], gout.inputs["Geometry"])
    obj = bpy.data.objects.new(GRASS_NAME, _grass_emitter(world, board))
    obj.modifiers.new(GRASS_NAME, "NODES").node_group = ng
    bpy.context.scene.collection.objects.link(obj)
    return obj


# ---------------------------------------------------------------------------------------------
# Clutter and the kerb


def _stone_mesh(name: str, rng: np.random.Generator) -> bpy.types.Mesh:
    """A pebble of unit length: an icosphere bumped by three random waves, flattened."""
    bm = bmesh.new()
    bmesh.ops.create_icosphere(bm, subdivisions=3, radius=0.5)
    dirs = rng.standard_normal((3, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    freq, phase = rng.uniform(2.0, 5.0, 3), rng.uniform(0.0, 2 * math.pi, 3)
    for v in bm.verts:
        n = np.array(v.co) / 0.5
        v.co *= 1.0 + 0.1 * float(np.sum(np.cos(freq * (dirs @ n) + phase)))
    ratio = rng.uniform(0.7, 0.9)
    bmesh.ops.scale(bm, vec=Vector((1.0, ratio, 0.6)), verts=bm.verts)
    bmesh.ops.translate(bm, vec=Vector((0.0, 0.0, 0.6 * 0.5 * 0.7)), verts=bm.verts)  # sunk 15 %
    return _to_mesh(bm, name)


def _leaf_mesh(name: str) -> bpy.types.Mesh:
    """A leaf of unit length along x: a pointed oval whose edges curl up."""
    bm = bmesh.new()
    ring = []
    for k in range(24):
        t = 2 * math.pi * k / 24
        x, y = 0.5 * math.cos(t), 0.2 * math.sin(t) * (1.0 - 0.35 * math.cos(t))
        ring.append(bm.verts.new((x, y, 0.02 + 0.06 * (2 * x) ** 2 + 0.25 * y * y)))
    centre = bm.verts.new((0.0, 0.0, 0.01))
    for k in range(24):
        bm.faces.new((centre, ring[k], ring[(k + 1) % 24]))
    return _to_mesh(bm, name)


def _twig_mesh(name: str) -> bpy.types.Mesh:
    """A twig of unit length along x, 3 % of it thick, with a slight bend."""
    bm = bmesh.new()
    bmesh.ops.create_cone(bm, cap_ends=True, segments=6, radius1=0.015, radius2=0.01, depth=1.0)
    bmesh.ops.rotate(bm, cent=Vector(), matrix=Matrix.Rotation(math.pi / 2, 3, "Y"), verts=bm.verts)
    for v in bm.verts:
        v.co.y += 0.04 * (1.0 - (2 * v.co.x) ** 2)
        v.co.z += 0.015
    return _to_mesh(bm, name)


def _add_block(bm: bmesh.types.BMesh, size: tuple[float, float, float], bottom_z: float) -> None:
    """A box of ``size`` (x, y, z) centred on the z axis, its bottom at ``bottom_z``."""
    verts = bmesh.ops.create_cube(bm, size=1.0)["verts"]
    bmesh.ops.scale(bm, vec=Vector(size), verts=verts)
    bmesh.ops.translate(bm, vec=Vector((0.0, 0.0, bottom_z + size[2] / 2.0)), verts=verts)


def _box_mesh(name: str) -> bpy.types.Mesh:
    """A cardboard box of unit length, bevelled."""
    bm = bmesh.new()
    _add_block(bm, (1.0, 0.72, 0.7), 0.0)
    bmesh.ops.bevel(bm, geom=list(bm.edges), offset=0.012, segments=2, affect="EDGES")
    return _to_mesh(bm, name)


def _cone_mesh(name: str) -> bpy.types.Mesh:
    """A traffic cone of unit height: a square rubber base and a tapered body."""
    bm = bmesh.new()
    _add_block(bm, (0.62, 0.62, 0.035), 0.0)
    body = bmesh.ops.create_cone(bm, cap_ends=True, segments=32, radius1=0.2, radius2=0.035,
                                 depth=0.965)["verts"]  # fmt: skip
    bmesh.ops.translate(bm, vec=Vector((0.0, 0.0, 0.035 + 0.965 / 2)), verts=body)
    return _to_mesh(bm, name)


def _to_mesh(bm: bmesh.types.BMesh, name: str) -> bpy.types.Mesh:
    mesh = bpy.data.meshes.new(name)
    bm.to_mesh(mesh)
    bm.free()
    mesh.shade_smooth()
    return mesh


def _clutter_material(name: str, stops: list[tuple[float, RGB]], roughness: float,
                      grain_scale: float) -> bpy.types.Material:  # fmt: skip
    """A material whose colour is the object's tint (its colour's red channel) through
    ``stops``, with a fine grain and its bump."""
    mat, bsdf = bsdf_material(name, roughness)
    s = Shader(mat)
    uv = s.coords("Object")
    grain = s.noise(uv, grain_scale, 4.0, 0.6, "3D")
    tint = s.separate(s.object_info("Color"))[0]
    colour = s.mix(s.ramp(tint, stops), (0.8, 0.8, 0.8), s.math("MULTIPLY", grain, 0.5),
                   "MULTIPLY")  # fmt: skip
    if name == "cone":  # the cone's white reflective band and its black base
        z = s.separate(uv)[2]
        band = s.math("MULTIPLY", s.band(z, 0.48, 0.49), s.band(z, 0.66, 0.65))
        colour = s.mix(colour, (0.7, 0.7, 0.7), band)
        colour = s.mix(colour, (0.02, 0.02, 0.02), s.band(z, 0.04, 0.035))
    if name == "box":  # a strip of brown tape along its top
        _, y, z = s.separate(uv)
        tape = s.math("MULTIPLY", s.band(s.math("ABSOLUTE", y), 0.055, 0.05), s.band(z, 0.68, 0.69))
        colour = s.mix(colour, (0.42, 0.3, 0.14), tape)
    s.links.new(colour, bsdf.inputs["Base Color"])
    s.links.new(s.bump(grain, 0.3, 0.002), bsdf.inputs["Normal"])
    return mat


def _clutter_materials() -> dict[str, bpy.types.Material]:
    return {
        "stone": _clutter_material("stone", [(0.0, (0.09, 0.085, 0.08)), (0.5, (0.25, 0.23, 0.2)),
                                             (1.0, (0.45, 0.42, 0.36))], 0.8, 30.0),
        "leaf": _clutter_material("leaf", [(0.0, (0.05, 0.12, 0.02)), (0.3, (0.35, 0.25, 0.03)),
                                           (0.6, (0.45, 0.12, 0.02)), (1.0, (0.16, 0.08, 0.03))],
                                  0.6, 40.0),
        "twig": _clutter_material("twig", [(0.0, (0.05, 0.035, 0.02)), (1.0, (0.16, 0.12, 0.08))],
                                  0.9, 60.0),
        "box": _clutter_material("box", [(0.0, (0.30, 0.19, 0.09)), (1.0, (0.48, 0.35, 0.2))],
                                 0.85, 8.0),
        "cone": _clutter_material("cone", [(0.0, (0.75, 0.12, 0.01)), (1.0, (0.85, 0.2, 0.02))],
                                  0.5, 5.0),
    }  # fmt: skip


def _meshes(rng: np.random.Generator) -> dict[tuple[str, int], bpy.types.Mesh]:
    meshes = {("stone", i): _stone_mesh(f"stone {i}", rng) for i in range(STONE_VARIANTS)}
    for kind, make in (("leaf", _leaf_mesh), ("twig", _twig_mesh), ("box", _box_mesh),
                       ("cone", _cone_mesh)):  # fmt: skip
        meshes[(kind, 0)] = make(kind)
    return meshes


def _item_z_m(item: ClutterItem, world: WorldConfig, board: BoardConfig) -> float:
    """Height [m] of an object's base: the ground's top, or the print's surface under it."""
    if item.on_board:
        return float(board_surface_z_m(board, np.array(item.x_m), np.array(item.y_m)))
    return -world.ground_offset_m


def build_clutter(world: WorldConfig, board: BoardConfig) -> list[bpy.types.Object]:
    """The objects of :func:`pipeline.clutter.clutter_layout` and the kerb, in the collection
    ``CLUTTER_COLLECTION`` (objects of one kind share a mesh)."""
    items = clutter_layout(world, board)
    if not items and world.curb_distance_m <= 0.0:
        return []
    coll = bpy.data.collections.new(CLUTTER_COLLECTION)
    bpy.context.scene.collection.children.link(coll)
    rng = np.random.default_rng(np.random.SeedSequence([world.clutter_seed, 0x5701]))
    meshes, materials = _meshes(rng), _clutter_materials()
    for mesh_key, mesh in meshes.items():
        mesh.materials.append(materials[mesh_key[0]])
    objects = []
    for n, item in enumerate(items):
        variant = item.variant if item.kind == "stone" else 0
        obj = bpy.data.objects.new(f"{item.kind} {n}", meshes[(item.kind, variant)])
        obj.location = (item.x_m, item.y_m, _item_z_m(item, world, board))
        obj.rotation_euler = (0.0, 0.0, item.yaw_rad)
        obj.scale = (item.size_m,) * 3
        obj.color = (item.tint, 0.0, 0.0, 1.0)
        coll.objects.link(obj)
        objects.append(obj)
    if world.curb_distance_m > 0.0:
        objects.append(_kerb(world, coll))
    return objects


def _kerb(world: WorldConfig, coll: bpy.types.Collection) -> bpy.types.Object:
    """A bevelled concrete kerb of ``CURB_SIZE_M`` across the detail disc, its near face at
    y_W = ``curb_distance_m``."""
    width, height = CURB_SIZE_M
    length = 2.0 * world.detail_radius_m
    bm = bmesh.new()
    depth = height + 0.02  # its foot 2 cm into the ground
    _add_block(bm, (length, width, depth), -depth / 2.0)  # centred on its object's origin
    top = [
        e
        for e in bm.edges
        if all(v.co.z > 0 for v in e.verts) and abs(e.verts[0].co.x - e.verts[1].co.x) > 1
    ]
    bmesh.ops.bevel(bm, geom=top, offset=0.012, segments=3, affect="EDGES")
    mesh = bpy.data.meshes.new(CURB_NAME)
    bm.to_mesh(mesh)
    bm.free()
    look = GROUND_LOOKS["concrete"]
    mat, bsdf = bsdf_material("kerb", 0.9, "ShaderNodeBsdfDiffuse")
    s = Shader(mat)
    uv = s.coords("Object")
    grain = s.noise(uv, 40.0, 5.0, 0.65, "3D")
    colour = s.mix(look.dark, look.light, grain)
    colour = s.mix(colour, look.dark, s.math("MULTIPLY", s.noise(uv, 0.8, 3.0, 0.5, "3D"), 0.5))
    s.links.new(colour, bsdf.inputs["Color"])
    s.links.new(s.bump(grain, 0.2, 0.002), bsdf.inputs["Normal"])
    mesh.materials.append(mat)
    obj = bpy.data.objects.new(CURB_NAME, mesh)
    obj.location = (0.0, world.curb_distance_m + width / 2.0,
                    height - world.ground_offset_m - depth / 2.0)  # fmt: skip
    coll.objects.link(obj)
    return obj
