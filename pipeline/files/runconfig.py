"""A run's config, resolved by the one precedence rule, and the ``config.yaml`` it is stored in.

``RUN/config.yaml`` has three blocks: ``run`` (:class:`RunBlock`: what was flown, with which
seeds), ``provenance`` (package versions, code revision, machine) and ``config`` (the resolved
configuration). Every stage that writes a run writes it through :func:`write_run_config`, and
every stage resolves its configuration through :func:`resolve_config`:

    configs/default.yaml < RUN/config.yaml (stages given --run) < --config FILE < CLI options

(a run stored before the realistic flight existed gets ``configs/paper.yaml`` under its stored
config: :func:`pipeline.config.stored_config_layers`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from pipeline import seeds
from pipeline.config import Config, Layer, config_from_layers, config_to_dict, stored_config_layers
from pipeline.configio import load_yaml
from pipeline.errors import InputError
from pipeline.files.atomic import write_text_atomic, yaml_text
from pipeline.files.provenance import provenance
from pipeline.files.rundir import RunPaths, read_run_config


@dataclass(frozen=True)
class RunBlock:
    """The ``run`` block of ``config.yaml``: what a run holds and how its noise was seeded."""

    trajectory: str  # trajectory name, or "calibration" / "poses" for render-only runs
    duration_s: float  # flight duration [s]
    seed: int  # the run seed (every stream of pipeline.seeds derives from it)
    n_steps: int  # system steps (IMU/ground-truth rows)
    n_frames: int  # camera timestamps
    cycles_seed: int = field(default=-1)  # Cycles' seed; -1: derived from ``seed``
    streams: dict[str, list[str]] = field(default_factory=seeds.registry)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        if d["cycles_seed"] < 0:
            d["cycles_seed"] = seeds.cycles_seed(self.seed)
        return d


@dataclass(frozen=True)
class ResolvedConfig:
    """A stage's configuration and where it came from."""

    cfg: Config
    run: dict[str, Any]  # the stored run block ({} when the stage reads no run)
    sources: tuple[str, ...]  # the layers over default.yaml, lowest first


def resolve_config(
    *,
    run_dir: Path | None = None,
    config_file: Path | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> ResolvedConfig:
    """The configuration of a stage: default.yaml < run < file < command-line ``overrides``.

    Raises
    ------
    InputError
        ``run_dir`` is not a run directory (no or malformed ``config.yaml``).
    ConfigError
        A bad key or value in any layer (the message names the layer and the key).
    """
    layers: list[Layer] = []
    run: dict[str, Any] = {}
    if run_dir is not None:
        paths = RunPaths(Path(run_dir))
        if not paths.root.is_dir():
            raise InputError(f"{paths.root}: run directory not found")
        stored = read_run_config(paths)
        if not isinstance(stored["config"], dict):
            raise InputError(f"{paths.config}: malformed run config (config is not a mapping)")
        layers += stored_config_layers(stored["config"], str(paths.config))
        run = dict(stored.get("run") or {})
    if config_file is not None:
        layers.append((load_yaml(Path(config_file)), str(config_file)))
    if overrides:
        layers.append((overrides, "command line"))
    return ResolvedConfig(config_from_layers(layers), run, tuple(w for _, w in layers))


def run_config_text(run: RunBlock, cfg: Config) -> str:
    """The text of ``RUN/config.yaml``: run block, provenance, resolved config."""
    return yaml_text(
        {"run": run.to_dict(), "provenance": provenance(), "config": config_to_dict(cfg)}
    )


def write_run_config(paths: RunPaths, run: RunBlock, cfg: Config) -> None:
    """Write ``RUN/config.yaml`` (:func:`run_config_text`) atomically."""
    write_text_atomic(paths.config, run_config_text(run, cfg))
