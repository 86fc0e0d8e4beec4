"""The vehicle in its world: a '+' quadrotor drawn from the config, flown at each frame's pose.

:func:`build_vehicle` makes the airframe of ``airframe`` and ``vehicle`` (a central body, four
arms of ``vehicle.arm_length_m`` and ``vehicle.arm_thickness_m``, motors, two-blade
propellers of ``airframe.propeller_diameter_m`` on their rotor axes, the camera's housing
with its bottom face at the camera's centre), unlinked from the cached world and rebuilt at
every render, so the world's ``.blend`` does not depend on it. :func:`pose_vehicle` puts it at
the frame's body pose and turns each propeller to its rotor angle, keyed like the camera across
the blur window (``FramePlan.vehicle_keys``): the propellers blur over the exposure at the
recorded rotor speeds.

The propellers' shadow (``airframe.propeller_shadow``): ``average`` draws, beside each
propeller, a disc seen by shadow rays only whose transparency at each point is the share of the
blur window in which no blade covers it (:func:`_coverage_material`, from the rotor's angle at
the window's start and the angle it turns through): the exact time average of the turning
blades' shadow, without the speckle that one path a pixel, each at its own instant, makes of
it. The blades then cast no shadow. With no blur window, a rotor that barely turns, a rolling
shutter (each row has its own window) or ``sampled``, the blades cast it themselves.

What the camera sees of it: nothing. The camera looks down from the bottom face of its housing,
under the body; the arms, motors and propellers are above its image plane, so they cast their
shadow into the view but never appear in it (tested on the depth pass). The shadow is in view
only when the sun is high enough (docs/rendering.md "The vehicle and its shadow").
"""

from __future__ import annotations

import math

import bmesh
import bpy
from mathutils import Matrix, Quaternion, Vector

from blender.nodes import Shader, Socket
from pipeline.config import Config
from pipeline.dynamics import ROTOR_AXES_B
from pipeline.files.renderplan import FramePlan

VEHICLE_NAME = "Vehicle"
ROTOR_NAME = "Vehicle rotor {}"

#: the blade's pitch at the hub [deg] (the shadow's width along the blade)
BLADE_PITCH_DEG = 12.0
#: a blade's motion steps at least (2^4 + 1 = 17 instants: a turning blade sweeps a curve)
PROPELLER_MOTION_STEPS = 4
#: the custom property marking a propeller blade's mesh
PROPELLER_KEY = "quadvision_propeller"
#: the vehicle root's flag: its propellers' shadow is their average (``airframe.propeller_shadow``)
DISC_KEY = "quadvision_propeller_disc"
PROPELLER_NAME = "Vehicle propeller {}"
DISC_NAME = "Vehicle propeller disc {}"
#: below this turn over the blur window [rad] a rotor's blades cast their shadow themselves
MIN_TURN_RAD = 1e-3


def motion_steps(n_keys: int) -> int:
    """Cycles' ``motion_steps`` that samples an object at least at its ``n_keys`` exposure keys.

    Cycles evaluates a moving object at ``2^steps + 1`` instants evenly spread over the shutter
    (``steps`` 1, its default, is 3 instants: the window's start, centre and end, and a motion
    that turns within the window is cut to two straight pieces); 7 (129 instants) is its limit.
    """
    need = max(int(n_keys) - 1, 2)
    return min(7, max(1, math.ceil(math.log2(need))))


def _material(name: str, albedo: float, roughness: float) -> bpy.types.Material:
    mat = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    tree = mat.node_tree
    tree.nodes.clear()
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    bsdf = tree.nodes.new("ShaderNodeBsdfPrincipled")
    bsdf.inputs["Base Color"].default_value = (albedo, albedo, albedo, 1.0)
    bsdf.inputs["Roughness"].default_value = roughness
    tree.links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    return mat


def _coverage_material(half_chord_m: float, albedo: float) -> bpy.types.Material:
    """The shadow disc's material: opaque by the share of the blur window in which a blade of
    a two-blade propeller covers the point, transparent for the rest.

    In the disc's frame (the rotor's hub, not turning) a point at radius r and angle θ is
    under a blade at angle φ when θ - φ is within h(r) = asin(min(1, c / r)) of a multiple
    of π (c: the blade's half-chord in the rotor plane). Over the window the blade turns from
    φ0 through Δ > 0 (the object's colour: R = φ0 mod π, G = Δ [rad]); with F(x) the measure
    of that set in [0, x] (2h a period of π), the covered share is
    (F(θ - φ0) - F(θ - φ0 - Δ)) / Δ.
    """
    name = "vehicle_propeller_disc"
    mat = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    s = Shader(mat)
    s.nodes.clear()
    x, y, _ = s.separate(s.coords("Object"))
    r = s.math("MAXIMUM", s.math("SQRT", s.math("ADD", s.math("MULTIPLY", x, x),
                                                 s.math("MULTIPLY", y, y))), 1e-6)  # fmt: skip
    theta = s.math("ARCTAN2", y, x)
    h = s.math("ARCSINE", s.math("MINIMUM", s.math("DIVIDE", half_chord_m, r), 1.0))
    phi0, turn, _ = s.separate(s.object_info("Color"))

    def covered(u: Socket) -> Socket:  # F(u): the covered measure of [0, u]
        periods = s.math("FLOOR", s.math("DIVIDE", u, math.pi))
        rest = s.math("SUBTRACT", u, s.math("MULTIPLY", periods, math.pi))
        tail = s.math("MAXIMUM", s.math("SUBTRACT", rest, s.math("SUBTRACT", math.pi, h)), 0.0)
        within = s.math("ADD", s.math("MINIMUM", rest, h), tail)
        return s.math("ADD", s.math("MULTIPLY", periods, s.math("MULTIPLY", h, 2.0)), within)

    start = s.math("SUBTRACT", theta, phi0)
    swept = s.math("SUBTRACT", covered(start), covered(s.math("SUBTRACT", start, turn)))
    share = s.math("DIVIDE", swept, s.math("MAXIMUM", turn, MIN_TURN_RAD), clamp=True)
    out = s.nodes.new("ShaderNodeOutputMaterial")
    mix = s.nodes.new("ShaderNodeMixShader")
    clear = s.nodes.new("ShaderNodeBsdfTransparent")
    blade = s.nodes.new("ShaderNodeBsdfDiffuse")
    blade.inputs["Color"].default_value = (albedo, albedo, albedo, 1.0)
    s.links.new(share, mix.inputs["Fac"])
    s.links.new(clear.outputs[0], mix.inputs[1])
    s.links.new(blade.outputs[0], mix.inputs[2])
    s.links.new(mix.outputs[0], out.inputs["Surface"])
    return mat


def _disc(
    name: str, radius_m: float, material: bpy.types.Material, parent: bpy.types.Object,
    centre: tuple[float, float, float],
) -> bpy.types.Object:  # fmt: skip
    """A propeller's shadow disc of ``radius_m`` at ``centre`` in the body frame, seen only by
    shadow rays, hidden until :func:`pose_vehicle` turns it on."""
    bm = bmesh.new()
    bmesh.ops.create_circle(bm, cap_ends=True, segments=64, radius=radius_m)
    mesh = bpy.data.meshes.new(name)
    bm.to_mesh(mesh)
    bm.free()
    mesh.materials.append(material)
    obj = bpy.data.objects.new(name, mesh)
    obj.parent, obj.location = parent, centre
    for ray in ("camera", "diffuse", "glossy", "transmission", "volume_scatter"):
        setattr(obj, f"visible_{ray}", False)
    obj.hide_render = True
    return obj


def _part(
    name: str,
    size: tuple[float, float, float],
    centre: tuple[float, float, float],
    material: bpy.types.Material,
    parent: bpy.types.Object,
    *,
    cylinder: bool = False,
    rotation: Matrix | None = None,
) -> bpy.types.Object:
    """A box (or a vertical cylinder of diameter ``size[0]``) of ``size`` [m] at ``centre``
    in its parent's frame."""
    bm = bmesh.new()
    if cylinder:
        bmesh.ops.create_cone(bm, cap_ends=True, segments=24, radius1=0.5, radius2=0.5, depth=1.0)
    else:
        bmesh.ops.create_cube(bm, size=1.0)
    bmesh.ops.scale(bm, vec=Vector(size), verts=bm.verts)
    if rotation is not None:
        bmesh.ops.rotate(bm, cent=Vector((0.0, 0.0, 0.0)), matrix=rotation, verts=bm.verts)
    mesh = bpy.data.meshes.new(name)
    bm.to_mesh(mesh)
    bm.free()
    mesh.materials.append(material)
    obj = bpy.data.objects.new(name, mesh)
    obj.parent = parent
    obj.location = centre
    return obj


def remove_vehicle() -> None:
    """Delete every object of an earlier :func:`build_vehicle` (a render server's next run)."""
    for obj in [o for o in bpy.data.objects if o.name.startswith(VEHICLE_NAME)]:
        mesh = obj.data if obj.type == "MESH" else None
        bpy.data.objects.remove(obj, do_unlink=True)
        if mesh is not None and mesh.users == 0:
            bpy.data.meshes.remove(mesh)


def build_vehicle(scene: bpy.types.Scene, cfg: Config) -> bpy.types.Object | None:
    """The airframe of ``cfg`` linked into ``scene`` (module docstring); its root, an empty at
    the body frame B (x_B forward, z_B up), or ``None`` with ``airframe.enabled`` false."""
    remove_vehicle()
    a, v = cfg.airframe, cfg.vehicle
    if not a.enabled:
        return None
    root = bpy.data.objects.new(VEHICLE_NAME, None)
    root.rotation_mode = "QUATERNION"
    root[DISC_KEY] = a.propeller_shadow == "average"
    frame = _material("vehicle_frame", a.albedo, 0.45)
    blade = _material("vehicle_propeller", a.albedo, 0.35)
    half_chord = 0.5 * a.propeller_chord_m * math.cos(math.radians(BLADE_PITCH_DEG))
    disc = _coverage_material(half_chord, a.albedo)
    D, w = v.arm_length_m, v.arm_thickness_m
    bx, by, bz = a.body_size_m
    parts = [_part(f"{VEHICLE_NAME} body", (bx, by, bz), (0.0, 0.0, 0.0), frame, root)]
    arm_h = 0.5 * w  # a flat arm: as wide as vehicle.arm_thickness_m, half as high
    motor_top = 0.5 * arm_h + a.motor_height_m
    for i, (ax, ay) in enumerate(ROTOR_AXES_B):
        size = (D, w, arm_h) if ax else (w, D, arm_h)
        parts.append(_part(f"{VEHICLE_NAME} arm {i + 1}", size, (0.5 * D * ax, 0.5 * D * ay, 0.0),
                           frame, root))  # fmt: skip
        centre = (D * ax, D * ay, 0.5 * arm_h + 0.5 * a.motor_height_m)
        d = a.motor_diameter_m
        parts.append(_part(f"{VEHICLE_NAME} motor {i + 1}", (d, d, a.motor_height_m), centre,
                           frame, root, cylinder=True))  # fmt: skip
        rotor = bpy.data.objects.new(ROTOR_NAME.format(i + 1), None)
        rotor.parent, rotor.location = root, (D * ax, D * ay, motor_top + 0.005)
        rotor.rotation_mode = "XYZ"
        parts.append(rotor)
        pitch = Matrix.Rotation(math.radians(BLADE_PITCH_DEG), 3, "X")
        prop = _part(PROPELLER_NAME.format(i + 1),
                     (a.propeller_diameter_m, a.propeller_chord_m, 0.003), (0.0, 0.0, 0.0),
                     blade, rotor, rotation=pitch)  # fmt: skip
        prop[PROPELLER_KEY] = True
        parts.append(prop)
        parts.append(_disc(DISC_NAME.format(i + 1), 0.5 * a.propeller_diameter_m, disc, root,
                           tuple(rotor.location)))  # fmt: skip
    hx, hy, hz = a.housing_size_m
    px, py, pz = cfg.camera.p_B_C_m
    parts.append(_part(f"{VEHICLE_NAME} camera housing", (hx, hy, hz), (px, py, pz + 0.5 * hz),
                       frame, root))  # fmt: skip
    for obj in (root, *parts):
        scene.collection.objects.link(obj)
    return root


def pose_vehicle(scene: bpy.types.Scene, root: bpy.types.Object, frame: FramePlan) -> None:
    """Put the vehicle at the frame's body pose and its propellers at their rotor angles; with
    motion blur, keyed across the blur window as the camera (``frame.vehicle_keys``)."""
    rotors = [bpy.data.objects[ROTOR_NAME.format(i + 1)] for i in range(4)]
    for obj in (root, *rotors):
        obj.animation_data_clear()
    fps = scene.render.fps / scene.render.fps_base
    keys = frame.vehicle_keys
    centre = min(keys, key=lambda k: abs(k[0]))
    q0 = Matrix(centre[1][:3, :3].tolist()).to_quaternion()

    def place(T: object, angles: object) -> None:
        m = Matrix(T.tolist())  # type: ignore[attr-defined]
        q = m.to_quaternion()
        q.make_compatible(q0)
        root.location, root.rotation_quaternion = m.to_translation(), Quaternion(q)
        for rotor, angle in zip(rotors, angles):  # type: ignore[call-overload]
            rotor.rotation_euler = (0.0, 0.0, float(angle))

    if scene.render.use_motion_blur and len(keys) > 1:
        # Cycles reads the steps of each mesh itself (not of its parents, and empties are not
        # synced): every part gets the keys' steps, a blade at least PROPELLER_MOTION_STEPS
        steps = motion_steps(len(keys))
        for obj in root.children_recursive:
            if obj.type == "MESH":
                floor = PROPELLER_MOTION_STEPS if obj.get(PROPELLER_KEY) else 1
                obj.cycles.motion_steps = max(steps, floor)
        for tau, T, angles in keys:
            place(T, angles)
            f = 1.0 + tau * fps
            root.keyframe_insert("location", frame=f)
            root.keyframe_insert("rotation_quaternion", frame=f)
            for rotor in rotors:
                rotor.keyframe_insert("rotation_euler", frame=f)
    place(centre[1], centre[2])
    _shadow_discs(scene, root, keys)


def _shadow_discs(
    scene: bpy.types.Scene, root: bpy.types.Object,
    keys: tuple[tuple[float, object, object], ...],
) -> None:  # fmt: skip
    """Turn each propeller's shadow disc on, with its rotor's angle at the blur window's start
    and its turn through it (the object's colour), where its average is drawn (module
    docstring); else its blades cast the shadow."""
    blurred = scene.render.use_motion_blur and len(keys) > 1
    rolling = scene.cycles.rolling_shutter_type != "NONE"
    first, last = keys[0][2], keys[-1][2]
    for i in range(4):
        disc = bpy.data.objects.get(DISC_NAME.format(i + 1))
        blades = bpy.data.objects.get(PROPELLER_NAME.format(i + 1))
        if disc is None or blades is None:
            continue
        a, b = float(first[i]), float(last[i])  # type: ignore[index]
        lo, turn = min(a, b), abs(b - a)
        average = bool(root.get(DISC_KEY)) and blurred and not rolling and turn >= MIN_TURN_RAD
        disc.hide_render = not average
        blades.visible_shadow = not average
        if average:
            disc.color = (lo % math.pi, turn, 0.0, 1.0)
