"""The render presets the docs describe are the presets of configs/.

docs/rendering.md holds the one preset table of the docs (a row per profile and preset) and a
table of the settings every preset shares, each after a marker comment; every cell is compared
with the preset as `pipeline.config.load_config` resolves it (configs/default.yaml, and
configs/paper.yaml over it for the paper profile). The living docs' prose (README.md and
docs/*.md, not the dated pages of docs/results/) may name a preset's resolution or sample count
only as the config has it. No Blender.
"""

from __future__ import annotations

import dataclasses
import functools
import re
from collections.abc import Callable
from pathlib import Path

import pytest

from pipeline.config import CONFIG_DIR, load_config
from pipeline.config_render import RenderPreset

ROOT = Path(__file__).resolve().parents[1]
RENDERING = ROOT / "docs" / "rendering.md"
LIVING = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
PRESET_TABLE = "<!-- preset table:"
SHARED_TABLE = "<!-- preset settings shared by every preset"
PROFILE_FILES = {"default": None, "paper": CONFIG_DIR / "paper.yaml"}
# resolutions the docs may give that are no preset's: the crop of a frame shown in rendering.md
OTHER_RESOLUTIONS = {(1200, 800)}

FILTERS = {"box": "box", "gaussian": "Gaussian", "blackman_harris": "Blackman-Harris"}
DENOISERS = {"none": "none", "openimagedenoise": "OpenImageDenoise"}


def denoiser_cell(p: RenderPreset) -> str:
    """The denoiser as the table gives it: its quality and prefilter where not high/accurate."""
    if p.denoiser == "none":
        return "none"
    if (p.denoiser_quality, p.denoiser_prefilter) == ("high", "accurate"):
        return DENOISERS[p.denoiser]
    return f"{DENOISERS[p.denoiser]} ({p.denoiser_quality}, {p.denoiser_prefilter} prefilter)"


def ms(seconds: float) -> str:
    return f"{round(seconds * 1000.0, 6):g} ms"


# a column of the preset table: how the docs write the preset's value, and the fields it shows
COLUMNS: dict[str, tuple[Callable[[RenderPreset], str], tuple[str, ...]]] = {
    "resolution": (lambda p: f"{p.width_px} × {p.height_px}", ("width_px", "height_px")),
    "samples": (lambda p: str(p.samples), ("samples",)),
    "sub-pixels": (
        lambda p: "1" if p.supersample == 1 else f"{p.supersample} × {p.supersample}",
        ("supersample",),
    ),
    "adaptive threshold": (
        lambda p: "off" if p.adaptive_threshold == 0 else f"{p.adaptive_threshold:g}",
        ("adaptive_threshold",),
    ),
    "denoiser": (denoiser_cell, ("denoiser", "denoiser_quality", "denoiser_prefilter")),
    "pixel filter": (
        lambda p: f"{FILTERS[p.pixel_filter]} {p.pixel_filter_width_px:g} px",
        ("pixel_filter", "pixel_filter_width_px"),
    ),
    "board": (
        lambda p: (
            "mesh"
            if p.board_texels_per_square == 0
            else f"image, {p.board_texels_per_square} texels a square"
        ),
        ("board_texels_per_square",),
    ),
    "texture filter": (lambda p: p.texture_interpolation, ("texture_interpolation",)),
    "bounces": (lambda p: str(p.max_bounces), ("max_bounces",)),
    "sky light": (lambda p: p.sky_light, ("sky_light",)),
    "exposure": (
        lambda p: ms(p.shutter_s) if p.motion_blur else "none",
        ("motion_blur", "shutter_s"),
    ),
}
# a row of the shared table
SHARED: dict[str, tuple[Callable[[RenderPreset], str], tuple[str, ...]]] = {
    "sampling pattern": (lambda p: p.sampling_pattern, ("sampling_pattern",)),
    "view transform": (lambda p: p.view_transform, ("view_transform",)),
    "exposure compensation": (lambda p: f"{p.exposure_ev:g} EV", ("exposure_ev",)),
    "depth EXR": (lambda p: "on" if p.depth else "off", ("depth",)),
    "ground-truth passes": (
        lambda p: (
            ", ".join(n for n in ("segmentation", "normals", "flow") if getattr(p, n)) or "off"
        ),
        ("segmentation", "normals", "flow"),
    ),
}


@functools.cache
def presets() -> dict[tuple[str, str], RenderPreset]:
    """(preset, profile) -> the preset as that profile resolves it."""
    out = {}
    for profile, path in PROFILE_FILES.items():
        for name, preset in load_config(path).render.presets.items():
            out[(name, profile)] = preset
    return out


def table_after(text: str, marker: str) -> list[list[str]]:
    """The cells of the markdown table that follows the line holding ``marker``."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if marker in line) + 1
    rows = []
    for line in lines[start:]:
        if not line.startswith("|"):
            break
        rows.append([cell.strip() for cell in line.strip().strip("|").split("|")])
    assert len(rows) >= 3 and set(rows[1]) <= {"---"}, f"no table after {marker!r}"
    return [rows[0], *rows[2:]]


def preset_rows(text: str) -> dict[tuple[str, str], dict[str, str]]:
    header, *rows = table_after(text, PRESET_TABLE)
    assert header[:2] == ["preset", "profile"], header
    out: dict[tuple[str, str], dict[str, str]] = {}
    for row in rows:
        assert len(row) == len(header), row
        key = (row[0].strip("`"), row[1])
        assert key not in out, f"{key} twice in the preset table"
        out[key] = dict(zip(header[2:], row[2:], strict=True))
    return out


def mismatches(text: str, known: dict[tuple[str, str], RenderPreset] | None = None) -> list[str]:
    """Every cell of the two tables that differs from the presets (by default the configs')."""
    known = presets() if known is None else known
    bad = []
    for key, cells in preset_rows(text).items():
        preset = known.get(key)
        if preset is None:
            bad.append(f"{key}: no such preset in that profile")
            continue
        for column, doc in cells.items():
            want = COLUMNS[column][0](preset)
            if doc != want:
                bad.append(f"{key} {column}: docs say {doc!r}, configs say {want!r}")
    header, *rows = table_after(text, SHARED_TABLE)
    for setting, doc in rows:
        for key, preset in known.items():
            want = SHARED[setting][0](preset)
            if doc != want:
                bad.append(f"{key} {setting}: docs say {doc!r} for every preset, configs {want!r}")
    return bad


def test_the_preset_table_matches_the_configs() -> None:
    assert not mismatches(RENDERING.read_text())


def test_the_preset_table_has_every_preset_of_every_profile() -> None:
    assert set(preset_rows(RENDERING.read_text())) == set(presets())


def test_the_tables_show_every_setting_of_a_preset() -> None:
    text = RENDERING.read_text()
    header = table_after(text, PRESET_TABLE)[0]
    shared = [row[0] for row in table_after(text, SHARED_TABLE)[1:]]
    assert set(header[2:]) == set(COLUMNS) and set(shared) == set(SHARED)
    shown = {f for _, fields in [*COLUMNS.values(), *SHARED.values()] for f in fields}
    assert shown == {f.name for f in dataclasses.fields(RenderPreset)}


def test_a_changed_cell_or_config_value_fails() -> None:
    text = RENDERING.read_text()
    fast = "| `fast` | default | 640 × 360 | 1 | 2 × 2 |"
    assert fast in text
    assert mismatches(text.replace(fast, "| `fast` | default | 640 × 360 | 4 | 2 × 2 |"))
    assert mismatches(text.replace(fast, "| `fast` | default | 640 × 360 | 1 | 1 |"))
    changes = [
        (("paper", "paper"), {"samples": 8}),
        (("high", "default"), {"depth": False}),
        (("fast", "default"), {"denoiser": "openimagedenoise"}),
        (("paper", "default"), {"supersample": 3}),
    ]
    for key, change in changes:
        known = dict(presets())
        known[key] = dataclasses.replace(known[key], **change)
        assert mismatches(text, known), (key, change)


NAME = r"`(test|fast|paper|high)`(?:'s)?"
RESOLUTION_OF = re.compile(NAME + r"\s+(?:\(|at\s+)?(\d{3,4}) × (\d{3,4})")
SAMPLES_OF = re.compile(
    NAME + r"\s+(?:\(|at\s+|takes\s+|keeps\s+|renders\s+|draws\s+)?(\d+|one)[ -]samples?\b"
)
ANY_RESOLUTION = re.compile(r"\b(\d{3,4}) × (\d{3,4})\b")


@pytest.mark.parametrize("page", LIVING, ids=lambda p: str(p.relative_to(ROOT)))
def test_the_prose_gives_the_presets_figures(page: Path) -> None:
    text = page.read_text()
    by_name: dict[str, list[RenderPreset]] = {}
    for (name, _), preset in presets().items():
        by_name.setdefault(name, []).append(preset)
    bad = []
    for m in RESOLUTION_OF.finditer(text):
        size = (int(m[2]), int(m[3]))
        if size not in {(p.width_px, p.height_px) for p in by_name[m[1]]}:
            bad.append(m[0])
    for m in SAMPLES_OF.finditer(text):
        if "former" in text[max(0, m.start() - 24) : m.start()]:
            continue  # a preset as it was, named as such
        n = 1 if m[2] == "one" else int(m[2])
        if n not in {p.samples for p in by_name[m[1]]}:
            bad.append(m[0])
    sizes = {(p.width_px, p.height_px) for p in presets().values()} | OTHER_RESOLUTIONS
    bad += [m[0] for m in ANY_RESOLUTION.finditer(text) if (int(m[1]), int(m[2])) not in sizes]
    assert not bad, bad
