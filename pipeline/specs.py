"""The schemas of the sweep file and the dataset file, and their strict loaders.

Both files overlay ``configs/default.yaml`` (their ``base`` block, then per-setting or
per-flight layers) and are built with :func:`pipeline.configio.build`, so an unknown key, a
wrong type or a value out of range is a ConfigError naming the file and the dotted key. What the
blocks mean: :mod:`pipeline.stages.sweep` (docs/sweeps.md) and :mod:`pipeline.stages.dataset`
(docs/datasets.md); the stages resolve the files into configs.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from pipeline.configio import build, load_yaml, to_plain

# ---------------------------------------------------------------------------------------------
# The sweep file (python -m pipeline sweep --config SWEEP.yaml)


def slug(name: str) -> str:
    """A file-name form of a setting's name: lower case, runs of other characters as ``-``."""
    return re.sub(r"[^a-z0-9.]+", "-", name.lower()).strip("-.")


@dataclass(frozen=True)
class SweepBlock:
    """The ``sweep`` block of a sweep file."""

    trajectory: str
    preset: str  # the render preset
    seeds: tuple[int, ...] = (0,)
    duration_s: float | None = field(default=None, metadata={"gt": 0.0})
    calibration: Literal["synthetic", "rendered"] = "synthetic"
    ideal_samples: int = field(default=64, metadata={"min": 1})  # lattice points per pixel
    #: a setting's name: the report gives each other setting's PnP position error as a ratio
    #: to it over the frames both found, with a paired bootstrap interval
    baseline: str | None = None

    def validate(self) -> None:
        if not self.seeds:
            raise ValueError("seeds: give at least one seed")
        if len(set(self.seeds)) != len(self.seeds):
            raise ValueError(f"seeds: repeated seed in {list(self.seeds)}")


@dataclass(frozen=True)
class SweepSetting:
    """One setting of a sweep: a name and its overlay of the base config."""

    name: str
    set: dict[str, Any] = field(default_factory=dict)
    renderer: Literal["cycles", "ideal"] = "cycles"  # ideal: pipeline.vision.ideal, no Cycles

    def validate(self) -> None:
        if not slug(self.name):
            raise ValueError(f"name {self.name!r} has no letter or digit")


@dataclass(frozen=True)
class SweepSpec:
    """A whole sweep file."""

    sweep: SweepBlock
    settings: tuple[SweepSetting, ...]
    base: dict[str, Any] = field(default_factory=dict)

    def validate(self) -> None:
        if not self.settings:
            raise ValueError("settings: give at least one setting")
        seen: dict[str, str] = {}
        for s in self.settings:
            if slug(s.name) in seen:
                raise ValueError(f"settings: {s.name!r} and {seen[slug(s.name)]!r} share a name")
            seen[slug(s.name)] = s.name
        if self.sweep.baseline is not None and self.sweep.baseline not in seen.values():
            raise ValueError(f"sweep.baseline: {self.sweep.baseline!r} is not a setting's name")


def load_sweep_spec(path: Path) -> SweepSpec:
    """The sweep file at ``path``, validated (a ConfigError names the file and the key)."""
    return build(SweepSpec, load_yaml(path), str(path))


# ---------------------------------------------------------------------------------------------
# The dataset file (python -m pipeline dataset --config FILE)


@dataclass(frozen=True)
class DatasetBlock:
    """The ``dataset`` block of a dataset file."""

    preset: str = "fast"  # the render preset (--preset overrides it)
    seed: int = 0
    trajectories: tuple[str, ...] = ("hover", "random", "survey", "aggressive")
    duration_s: float | None = field(default=None, metadata={"gt": 0.0})
    shard_frames: int = field(default=10, metadata={"min": 1})
    recycle_frames: int = field(default=200, metadata={"min": 1})
    threads_per_worker: int = field(default=1, metadata={"min": 1})
    gps_origin_lat_lon_alt: tuple[float, float, float] = (-23.6437, -46.5277, 760.0)  # UFABC
    rosbag: bool = True
    #: the onboard filter's calibration for closed-loop flights (``controller.feedback:
    #: vision``): ``rendered`` (the calibrate stage's views at the preset) or ``synthetic``
    #: (drawn views: for frames too small to calibrate from)
    calibration: str = "rendered"

    def validate(self) -> None:
        if not self.trajectories:
            raise ValueError("trajectories: give at least one")
        if self.calibration not in ("rendered", "synthetic"):
            raise ValueError(f"calibration: rendered or synthetic, got {self.calibration!r}")
        lat, lon, _ = self.gps_origin_lat_lon_alt
        if not (-90.0 < lat < 90.0 and -180.0 <= lon <= 180.0):
            raise ValueError(f"gps_origin_lat_lon_alt: bad latitude/longitude {lat}, {lon}")


@dataclass(frozen=True)
class Vary:
    """One per-flight variation: a dotted config key drawn uniformly or from choices."""

    key: str
    uniform: tuple[Any, ...] | None = None
    choice: tuple[Any, ...] | None = None

    def validate(self) -> None:
        if (self.uniform is None) == (self.choice is None):
            raise ValueError(f"{self.key}: give exactly one of uniform or choice")
        if self.choice is not None and not self.choice:
            raise ValueError(f"{self.key}: choice is empty")
        if self.uniform is not None:
            if len(self.uniform) != 2:
                raise ValueError(f"{self.key}: uniform takes [low, high]")
            try:
                lo, hi = (np.asarray(v, dtype=np.float64) for v in self.uniform)
            except (TypeError, ValueError):
                raise ValueError(f"{self.key}: uniform bounds must be numbers") from None
            if lo.shape != hi.shape or lo.ndim > 1 or not np.all(np.isfinite([lo, hi])):
                raise ValueError(f"{self.key}: uniform bounds must be finite, of one shape")
            if np.any(hi < lo):
                raise ValueError(f"{self.key}: uniform high is below low")

    def draw(self, rng: np.random.Generator) -> Any:
        """One value (plain YAML data)."""
        if self.choice is not None:
            return to_plain(self.choice[int(rng.integers(len(self.choice)))])
        assert self.uniform is not None
        lo, hi = (np.asarray(v, dtype=np.float64) for v in self.uniform)
        x = rng.uniform(lo, hi)
        return x.tolist() if lo.ndim else float(x)


@dataclass(frozen=True)
class DatasetSpec:
    """A whole dataset file."""

    dataset: DatasetBlock = field(default_factory=DatasetBlock)
    base: dict[str, Any] = field(default_factory=dict)
    vary: tuple[Vary, ...] = ()

    def validate(self) -> None:
        keys = [v.key for v in self.vary]
        if len(set(keys)) != len(keys):
            raise ValueError(f"vary: a key appears twice in {keys}")


def load_dataset_spec(path: Path) -> DatasetSpec:
    """The dataset file at ``path``, validated (a ConfigError names the file and the key)."""
    return build(DatasetSpec, load_yaml(path), str(path))


# ---------------------------------------------------------------------------------------------
# The gallery file (python -m pipeline gallery --config FILE)


@dataclass(frozen=True)
class GalleryBlock:
    """The ``gallery`` block of a gallery file."""

    preset: str = "fast"  # the render preset of every tile
    seed: int = 0
    time_s: float = field(default=0.2, metadata={"min": 0.0})  # the hover's frame shown [s]


@dataclass(frozen=True)
class GallerySpec:
    """A whole gallery file: tiles, each a name and an overlay of ``base`` (like a sweep's
    settings), each one frame of a hover."""

    tiles: tuple[SweepSetting, ...]
    gallery: GalleryBlock = field(default_factory=GalleryBlock)
    base: dict[str, Any] = field(default_factory=dict)

    def validate(self) -> None:
        if not self.tiles:
            raise ValueError("tiles: give at least one tile")
        names = [slug(t.name) for t in self.tiles]
        if len(set(names)) != len(names):
            raise ValueError("tiles: two tiles share a name")


def load_gallery_spec(path: Path) -> GallerySpec:
    """The gallery file at ``path``, validated (a ConfigError names the file and the key)."""
    return build(GallerySpec, load_yaml(path), str(path))
