"""Clutter with height: where the world's stones, leaves, twigs, boxes and cones lie.

A pure function of the config's ``world`` and ``board`` sections (no Blender): the scene
builder (``blender/ground.py``) draws what :func:`clutter_layout` returns, and the tests check
its rules without rendering. Objects lie in the disc of ``world.detail_radius_m`` about the
board's centre, ``world.clutter_density_m2`` of them a square metre on average (a Poisson
count), their kind drawn by :data:`CLUTTER_KINDS`' weights and their size log-uniformly in the
kind's range, all from ``world.clutter_seed``.

Off the board: every object keeps its kind's clearance from the board's edge (the sheet's, or
its backing's where it has one), its footprint
plus the length of its shadow at the configured sun (``height / tan(elevation)``, the
elevation at least :data:`MIN_SHADOW_ELEVATION_DEG`), so neither it nor its shadow is on the
print. ``world.clutter_on_board`` more objects (leaves and twigs, what the wind puts on a
sheet) are laid on the printed squares: occluders on purpose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pipeline.board import footprint_half_sides_m
from pipeline.config import BoardConfig, WorldConfig

#: the sun elevation [deg] below which a tall object's shadow is taken at this one (a long
#: evening shadow would push boxes and cones out of every view)
MIN_SHADOW_ELEVATION_DEG = 20.0
#: the kinds an occluder on the board is drawn from
ON_BOARD_KINDS = ("leaf", "twig")
#: how many stone meshes the builder makes (an object's ``variant`` picks one)
STONE_VARIANTS = 6


@dataclass(frozen=True)
class ClutterKind:
    """One kind of object: its share of the draws, its size range [m] (the longest side) and
    its height as a fraction of its size."""

    weight: float
    size_m: tuple[float, float]
    height_ratio: float


#: the kinds and their sizes: pebbles to cobbles, leaves of 4-12 cm, twigs of 10-40 cm,
#: cardboard boxes of 20-45 cm, traffic cones of 30-50 cm (the common heights)
CLUTTER_KINDS: dict[str, ClutterKind] = {
    "stone": ClutterKind(0.47, (0.02, 0.12), 0.6),
    "leaf": ClutterKind(0.32, (0.04, 0.12), 0.05),
    "twig": ClutterKind(0.17, (0.10, 0.40), 0.03),
    "box": ClutterKind(0.02, (0.20, 0.45), 0.7),
    "cone": ClutterKind(0.02, (0.30, 0.50), 1.0),
}


#: the kinds an indoor floor keeps of the outdoor mix (no stones, leaves or twigs)
FLOOR_KINDS = ("box", "cone")


def kind_weights(world: WorldConfig) -> dict[str, float]:
    """Each kind's weight in the draws (:data:`CLUTTER_KINDS`'); on the indoor floor
    (``ground_texture: floor``) only :data:`FLOOR_KINDS` keep theirs, so the floor has their
    share of the density (4 %: a box or a cone every 30 m² at the default 0.8)."""
    floor = world.ground_texture == "floor"
    return {name: kind.weight if not floor or name in FLOOR_KINDS else 0.0
            for name, kind in CLUTTER_KINDS.items()}  # fmt: skip


@dataclass(frozen=True)
class ClutterItem:
    """One object: its kind, centre on the ground (x_W, y_W) [m], heading about z_W [rad],
    size [m] (its longest side; the cone's height), stone mesh ``variant`` and ``tint`` in
    [0, 1) (its colour within the kind's range)."""

    kind: str
    x_m: float
    y_m: float
    yaw_rad: float
    size_m: float
    variant: int
    tint: float
    on_board: bool = False

    @property
    def height_m(self) -> float:
        return self.size_m * CLUTTER_KINDS[self.kind].height_ratio


def clearance_m(item: ClutterItem, world: WorldConfig) -> float:
    """How far [m] ``item``'s centre stays from the board's edge: half its size (its
    footprint, any heading) plus its shadow's length at the sun of ``world``."""
    elevation = math.radians(max(world.sun_elevation_deg, MIN_SHADOW_ELEVATION_DEG))
    return item.size_m / 2.0 + item.height_m / math.tan(elevation)


def distance_to_board_m(board: BoardConfig, x_m: float, y_m: float) -> float:
    """Distance [m] from (x, y) to the board's rectangle on the ground, the sheet or its backing
    (:func:`pipeline.board.footprint_half_sides_m`; 0 on or inside it)."""
    hx, hy = footprint_half_sides_m(board)
    return math.hypot(max(abs(x_m) - hx, 0.0), max(abs(y_m) - hy, 0.0))


def _draw(rng: np.random.Generator, kind: str, x: float, y: float, on_board: bool) -> ClutterItem:
    lo, hi = CLUTTER_KINDS[kind].size_m
    size = float(np.exp(rng.uniform(math.log(lo), math.log(hi))))
    yaw = float(rng.uniform(0.0, 2.0 * math.pi))
    variant, tint = int(rng.integers(STONE_VARIANTS)), float(rng.uniform())
    return ClutterItem(kind, x, y, yaw, size, variant, tint, on_board)


def clutter_layout(world: WorldConfig, board: BoardConfig) -> list[ClutterItem]:
    """The world's clutter, deterministic in ``world.clutter_seed`` (module docstring).

    The count off the board is Poisson with mean ``clutter_density_m2 · π detail_radius_m²``
    (times the kinds' share on the floor, :func:`kind_weights`);
    a drawn position that breaks its clearance (or the curb's footprint) is drawn again, up to
    a hundred times an object, so a crowded world has fewer objects than asked for rather than
    objects on the print.
    """
    rng = np.random.default_rng(np.random.SeedSequence([world.clutter_seed, 0xC1A7]))
    radius = world.detail_radius_m
    shares = kind_weights(world)
    kinds = list(shares)
    weights = np.array([shares[k] for k in kinds])
    share = weights.sum() / sum(k.weight for k in CLUTTER_KINDS.values())
    count = int(rng.poisson(world.clutter_density_m2 * share * math.pi * radius**2))
    items: list[ClutterItem] = []
    for _ in range(count):
        kind = kinds[int(rng.choice(len(kinds), p=weights / weights.sum()))]
        for _attempt in range(100):
            r, phi = radius * math.sqrt(rng.uniform()), rng.uniform(0.0, 2.0 * math.pi)
            item = _draw(rng, kind, r * math.cos(phi), r * math.sin(phi), False)
            clear = distance_to_board_m(board, item.x_m, item.y_m) >= clearance_m(item, world)
            if clear and not _on_curb(world, item):
                items.append(item)
                break
    hx = board.squares_x * board.square_m / 2.0
    hy = board.squares_y * board.square_m / 2.0
    for _ in range(world.clutter_on_board):
        kind = ON_BOARD_KINDS[int(rng.integers(len(ON_BOARD_KINDS)))]
        items.append(_draw(rng, kind, float(rng.uniform(-hx, hx)), float(rng.uniform(-hy, hy)),
                           True))  # fmt: skip
    return items


def _on_curb(world: WorldConfig, item: ClutterItem) -> bool:
    """Whether ``item`` would lie on or against the curb (``world.curb_distance_m`` > 0)."""
    if world.curb_distance_m <= 0.0:
        return False
    near = world.curb_distance_m - item.size_m / 2.0
    return bool(item.y_m > near)
