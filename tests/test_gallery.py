"""The gallery stage: tiles rendered once into one contact sheet, a rerun renders nothing."""

from __future__ import annotations

from pathlib import Path

import cv2
import pytest
import yaml

from pipeline.errors import ConfigError
from pipeline.stages import gallery as G

TINY = {
    "gallery": {"preset": "test", "seed": 0, "time_s": 0.1},
    "tiles": [
        {"name": "default", "set": {}},
        {"name": "Blender's encoding, near", "set": {"imaging": {"enabled": False},
                                                      "sim": {"altitude_m": 1.6}}},
    ],
}  # fmt: skip


def write(tmp_path: Path, data: dict) -> Path:
    f = tmp_path / "gallery.yaml"
    f.write_text(yaml.safe_dump(data, sort_keys=False))
    return f


@pytest.mark.bpy
def test_the_gallery_draws_every_tile_once(tmp_path, monkeypatch):
    out, work = tmp_path / "gallery.png", tmp_path / "runs"
    G.make_gallery(write(tmp_path, TINY), out, work, progress=False)
    img = cv2.imread(str(out))
    assert img is not None and img.shape[1] > img.shape[0] > 150  # two tiles side by side
    for name in ("default", "blender-s-encoding-near"):
        frames = list((work / name / "mav0" / "cam0" / "data").glob("*.png"))
        assert len(frames) == 1, name  # one frame a tile, t = 0.1 s
    assert (work / "default" / "mav0" / "cam0" / "develop.yaml").is_file()  # the sensor model
    assert not (work / "blender-s-encoding-near" / "mav0" / "cam0" / "develop.yaml").exists()
    before = out.read_bytes()

    def no_render(*a: object, **k: object) -> None:
        raise AssertionError("the rerun rendered")

    monkeypatch.setattr(G, "launch_renderer", no_render)
    G.make_gallery(write(tmp_path, TINY), out, work, progress=False)
    assert out.read_bytes() == before  # the same sheet, nothing rendered again


@pytest.mark.parametrize(
    "change, message",
    [
        ({"tiles": []}, "at least one tile"),
        ({"tiles": [{"name": "a", "set": {"world": {"sun_elevation_deg": "high"}}}]},
         "sun_elevation_deg"),
        ({"tiles": [{"name": "a", "set": {}}, {"name": "A", "set": {}}]}, "share a name"),
        ({"gallery": {"preset": "ultra"}}, "ultra"),
        ({"gallery": {"bogus": 1}}, "gallery.bogus: unknown key"),
    ],
)  # fmt: skip
def test_a_bad_gallery_file_is_one_line_naming_the_key(tmp_path, change, message):
    with pytest.raises(ConfigError, match=message) as e:
        G.make_gallery(write(tmp_path, {**TINY, **change}), tmp_path / "g.png", tmp_path / "r",
                       progress=False)  # fmt: skip
    assert "\n" not in str(e.value) and not (tmp_path / "g.png").exists()
