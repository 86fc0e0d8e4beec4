"""The ``gallery`` stage: one contact sheet of the world's variety, a frame of a hover per tile.

``python -m pipeline gallery [--config FILE] [--out PNG] [--work DIR] [--no-progress]``

The gallery file (``configs/gallery.yaml``) names its tiles like a sweep's settings: each tile
is an overlay of the file's ``base`` over ``configs/default.yaml`` (a ground, a sun, a height, a
camera). Every tile flies the hover of its config for ``gallery.time_s`` and renders that one
frame with ``gallery.preset`` (through the sensor model when ``imaging.enabled``), in its own
run directory under ``--work`` (default ``runs/gallery``; a rerun renders only what is missing);
then the tiles are drawn into one image (default ``docs/gallery.jpg``, JPEG; ``.png``: PNG;
atomic) whose title names the preset, the seed, the code revision and the command that made it.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from pipeline.config import config_from_layers
from pipeline.errors import ConfigError, InputError
from pipeline.files.provenance import code_revision
from pipeline.files.runconfig import resolve_config
from pipeline.files.rundir import RunPaths, frames_complete, read_cam_index, write_cam_index
from pipeline.report.plots import SheetFrame, contact_sheet
from pipeline.specs import GallerySpec, load_gallery_spec, slug
from pipeline.stages.common import launch_renderer
from pipeline.stages.develop import develop_run
from pipeline.stages.simulate import simulate

DEFAULT_FILE = Path("configs/gallery.yaml")


def tile_run(spec: GallerySpec, i: int, where: str, work: Path) -> Path:
    """Tile ``i``'s one-frame run in ``work``: flown, rendered (resumed) and developed."""
    tile = spec.tiles[i]
    run = work / slug(tile.name)
    if not RunPaths(run).config.is_file():
        cfg = config_from_layers([
            (spec.base, f"{where}: base"),
            (tile.set, f"{where}: tiles[{i}] ({tile.name})"),
            ({"seed": spec.gallery.seed}, f"{where}: gallery.seed"),
        ])  # fmt: skip
        cfg.preset(spec.gallery.preset)
        simulate(cfg, "hover", run, spec.gallery.time_s + 0.05, force=True, progress=False)
        cam = RunPaths(run).cam
        t_ns = read_cam_index(cam)[0]
        j = int(np.argmin(np.abs(t_ns - spec.gallery.time_s * 1e9)))
        write_cam_index(cam, t_ns[[j]])
    paths = RunPaths(run)
    if not frames_complete(paths):
        launch_renderer(run, spec.gallery.preset, progress=False)
        if resolve_config(run_dir=run).cfg.imaging.enabled:
            develop_run(run, progress=False)
    return run


def make_gallery(
    config: Path = DEFAULT_FILE,
    out: Path = Path("docs/gallery.jpg"),
    work: Path = Path("runs/gallery"),
    *,
    progress: bool = True,
) -> Path:
    """Render every tile of the gallery file ``config`` and draw them into ``out``.

    Raises
    ------
    UserError
        A bad gallery file (ConfigError naming the key), a failed render (RenderFailed).
    """
    if not Path(config).is_file():
        raise ConfigError(f"{config}: gallery file not found")
    spec = load_gallery_spec(Path(config))
    frames = []
    for i, tile in enumerate(tqdm(spec.tiles, desc="gallery", unit="tile", disable=not progress)):
        paths = RunPaths(tile_run(spec, i, str(config), Path(work)))
        (t,) = read_cam_index(paths.cam)[0]
        image = cv2.imread(str(paths.frame(int(t))), cv2.IMREAD_COLOR)
        if image is None:
            raise InputError(f"{paths.frame(int(t))}: not a readable image")
        frames.append(SheetFrame(image[..., ::-1], tile.name, None, None, None))
    g = spec.gallery
    title = (f"The world's variety: `{g.preset}` preset, one frame of a hover at "
             f"t = {g.time_s:g} s, seed {g.seed}, code {code_revision()}\n"
             f"python -m pipeline gallery --config {Path(config).as_posix()}")  # fmt: skip
    contact_sheet(Path(out), frames, title, legend=False)
    return Path(out)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", type=Path, default=DEFAULT_FILE, help="gallery file")
    p.add_argument(
        "--out", type=Path, default=Path("docs/gallery.jpg"), help="the sheet (.jpg or .png)"
    )
    p.add_argument("--work", type=Path, default=Path("runs/gallery"), help="the tiles' runs")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run_cli(args: argparse.Namespace) -> int:
    out = make_gallery(args.config, args.out, args.work, progress=not args.no_progress)
    print(f"wrote {out}")
    return 0
