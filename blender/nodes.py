"""Shader node helpers: one material's node tree built by calls instead of node-by-node wiring.

:class:`Shader` wraps a material's tree; each method adds one node (or a few) and returns the
output socket, so a procedural texture reads as the expression it is. Inputs are sockets or
constants (floats for scalars, 3-tuples for colours). Used by the world (``blender/scene.py``,
``blender/ground.py``); nothing here knows the config.
"""

from __future__ import annotations

from typing import Any

import bpy

Socket = Any  # a bpy.types.NodeSocket, or a constant for an input
RGB = tuple[float, float, float]


def bsdf_material(
    name: str, roughness: float, node_type: str = "ShaderNodeBsdfPrincipled"
) -> tuple[bpy.types.Material, bpy.types.Node]:
    """A new material whose node tree is one BSDF (Principled by default) feeding the output."""
    mat = bpy.data.materials.new(name)
    tree = mat.node_tree
    tree.nodes.clear()
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    bsdf = tree.nodes.new(node_type)
    bsdf.inputs["Roughness"].default_value = roughness
    tree.links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    return mat, bsdf


def rgba_input(node: bpy.types.Node, name: str) -> bpy.types.NodeSocket:
    """The colour-typed input ``name`` of a Mix node (it has one per data type)."""
    return next(s for s in node.inputs if s.name == name and s.type == "RGBA")


def rgba_output(node: bpy.types.Node) -> bpy.types.NodeSocket:
    """The colour-typed ``Result`` output of a Mix node."""
    return next(s for s in node.outputs if s.name == "Result" and s.type == "RGBA")


class Shader:
    """Builder of one material's node tree (``mat.node_tree``)."""

    def __init__(self, mat: bpy.types.Material) -> None:
        self.nodes, self.links = mat.node_tree.nodes, mat.node_tree.links

    def _set(self, target: bpy.types.NodeSocket, value: Socket) -> None:
        if isinstance(value, tuple):
            target.default_value = (*value, 1.0) if len(value) == 3 else value
        elif isinstance(value, (int, float)):
            target.default_value = value
        else:
            self.links.new(value, target)

    def coords(self, kind: str = "Object", scale: float = 1.0,
               offset: RGB = (0.0, 0.0, 0.0)) -> Socket:  # fmt: skip
        """Texture coordinates ``kind`` (Object: metres in the object's frame) × ``scale`` +
        ``offset``."""
        coord, mapping = self.nodes.new("ShaderNodeTexCoord"), self.nodes.new("ShaderNodeMapping")
        mapping.inputs["Scale"].default_value = (scale,) * 3
        mapping.inputs["Location"].default_value = offset
        self.links.new(coord.outputs[kind], mapping.inputs["Vector"])
        return mapping.outputs["Vector"]

    def noise(self, vector: Socket, scale: float, detail: float, roughness: float,
              dims: str = "2D") -> Socket:  # fmt: skip
        """Perlin fBm in [0, 1] (its ``Fac``)."""
        n = self.nodes.new("ShaderNodeTexNoise")
        n.noise_dimensions = dims
        for name, value in (("Scale", scale), ("Detail", detail), ("Roughness", roughness)):
            n.inputs[name].default_value = value
        self.links.new(vector, n.inputs["Vector"])
        return n.outputs["Fac"]

    def voronoi(self, vector: Socket, scale: float, feature: str = "F1",
                randomness: float = 1.0, dims: str = "2D") -> bpy.types.Node:  # fmt: skip
        """A Voronoi texture node (outputs Distance, Color, Position)."""
        v = self.nodes.new("ShaderNodeTexVoronoi")
        v.feature, v.voronoi_dimensions = feature, dims
        v.inputs["Scale"].default_value = scale
        v.inputs["Randomness"].default_value = randomness
        self.links.new(vector, v.inputs["Vector"])
        return v

    def mix(self, a: Socket, b: Socket, factor: Socket, blend: str = "MIX") -> Socket:
        """Colour ``a`` → ``b`` by ``factor`` (``blend``: MIX, MULTIPLY, ...)."""
        m = self.nodes.new("ShaderNodeMix")
        m.data_type, m.blend_type = "RGBA", blend
        self._set(rgba_input(m, "A"), a)
        self._set(rgba_input(m, "B"), b)
        self._set(m.inputs["Factor"], factor)
        return rgba_output(m)

    def math(self, op: str, a: Socket, b: Socket = 0.0, clamp: bool = False) -> Socket:
        """A scalar Math node (``op``: ADD, MULTIPLY, ABSOLUTE, LESS_THAN, ...)."""
        m = self.nodes.new("ShaderNodeMath")
        m.operation, m.use_clamp = op, clamp
        self._set(m.inputs[0], a)
        self._set(m.inputs[1], b)
        return m.outputs["Value"]

    def band(self, value: Socket, low: float, high: float) -> Socket:
        """``smoothstep(low, high, value)`` in [0, 1] (a soft threshold; low > high inverts)."""
        m = self.nodes.new("ShaderNodeMapRange")
        m.interpolation_type = "SMOOTHSTEP"
        self._set(m.inputs["Value"], value)
        m.inputs["From Min"].default_value, m.inputs["From Max"].default_value = low, high
        return m.outputs["Result"]

    def map_range(self, value: Socket, lo: float, hi: float, to_lo: float, to_hi: float) -> Socket:
        """``value`` mapped linearly from [lo, hi] to [to_lo, to_hi], clamped."""
        m = self.nodes.new("ShaderNodeMapRange")
        m.interpolation_type, m.clamp = "LINEAR", True
        self._set(m.inputs["Value"], value)
        for name, v in (("From Min", lo), ("From Max", hi), ("To Min", to_lo), ("To Max", to_hi)):
            m.inputs[name].default_value = v
        return m.outputs["Result"]

    def ramp(self, value: Socket, stops: list[tuple[float, RGB]],
             interpolation: str = "LINEAR") -> Socket:  # fmt: skip
        """A colour ramp through ``stops`` (position, colour)."""
        r = self.nodes.new("ShaderNodeValToRGB")
        r.color_ramp.interpolation = interpolation
        elements = r.color_ramp.elements
        while len(elements) < len(stops):
            elements.new(0.5)
        for element, (position, colour) in zip(elements, stops):
            element.position, element.color = position, (*colour, 1.0)
        self._set(r.inputs["Fac"], value)
        return r.outputs["Color"]

    def separate(self, vector: Socket) -> tuple[Socket, Socket, Socket]:
        s = self.nodes.new("ShaderNodeSeparateXYZ")
        self.links.new(vector, s.inputs["Vector"])
        return s.outputs["X"], s.outputs["Y"], s.outputs["Z"]

    def object_info(self, output: str) -> Socket:
        """The instance's Object Info output (Color, Random, ...)."""
        return self.nodes.new("ShaderNodeObjectInfo").outputs[output]

    def bump(self, height: Socket, strength: float, distance_m: float,
             normal: Socket | None = None) -> Socket:  # fmt: skip
        """A bump map's normal from ``height`` (over ``normal`` if given)."""
        b = self.nodes.new("ShaderNodeBump")
        b.inputs["Strength"].default_value = strength
        b.inputs["Distance"].default_value = distance_m
        self._set(b.inputs["Height"], height)
        if normal is not None:
            self.links.new(normal, b.inputs["Normal"])
        return b.outputs["Normal"]
