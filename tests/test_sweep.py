"""The sweep stage: settings, render keys, a tiny end-to-end sweep and its cache."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
import yaml

from pipeline.cli import main as cli_main
from pipeline.config import CONFIG_DIR
from pipeline.specs import load_sweep_spec
from pipeline.stages import sweep as S

TINY = {
    "sweep": {"trajectory": "hover", "duration_s": 0.3, "seeds": [0], "preset": "test"},
    "base": {
        "sim": {"altitude_m": 1.6},  # squares ≈ 25 px at 320 × 180
        "board": {"curl_m": 0.0, "sag_m": 0.0, "waviness_m": 0.0},  # the ideal renderer's plane
        "imaging": {"enabled": True, "shot_noise": False, "read_noise_e": 0.0,  # and no look:
                    "color_filter": "rgb", "white_balance": "none",  # the renderers compared
                    "vignetting_cos4": False, "prnu_pct": 0.0,
                    "dsnu_e": 0.0, "hot_pixel_fraction": 0.0},  # alone
        "vision": {"calibration": {"n_images": 20}},  # (not the paper's 70: a tiny camera)
    },
    "settings": [
        {"name": "base", "set": {}},
        {"name": "JPEG 40", "set": {"imaging": {"jpeg_quality": 40}}},
        {"name": "exposure 4 ms",
         "set": {"render": {"presets": {"test": {"motion_blur": True, "shutter_s": 0.004}}}}},
        {"name": "ideal", "set": {}, "renderer": "ideal"},
    ],
}  # fmt: skip


def write(tmp_path: Path, data: dict) -> Path:
    f = tmp_path / "sweep.yaml"
    f.write_text(yaml.safe_dump(data, sort_keys=False))
    return f


def test_render_key_ignores_what_acts_after_the_render(tmp_path: Path) -> None:
    spec = load_sweep_spec(write(tmp_path, TINY))
    base, jpeg, blur, ideal = S.resolve_jobs(spec, "tiny")
    assert base.render_key == jpeg.render_key != blur.render_key
    assert ideal.render_key not in (base.render_key, blur.render_key)
    assert len({base.config_hash, jpeg.config_hash, blur.config_hash}) == 3
    assert ideal.config_hash == base.config_hash  # the same config, another renderer
    lens = {"name": "lens", "set": {"camera": {"distortion_k1_k2_p1_p2_k3": [-0.1, 0, 0, 0, 0]}}}
    late = {"name": "late", "set": {"vision": {"latency_ms": 30.0}}}
    mount = {"name": "mount", "set": {"camera": {"mount_error_euler321_deg": [0.2, 0.0, 0.0]}}}
    variants = {**TINY, "settings": [lens, late, mount]}
    other = S.resolve_jobs(load_sweep_spec(write(tmp_path, variants)), "tiny")
    assert other[0].render_key == other[1].render_key == base.render_key != other[2].render_key


def test_a_baseline_pairs_only_frames_of_the_same_flight() -> None:
    """Frames pair by flight (the hash of the ground truth) and timestamp: a setting flown
    elsewhere (another height) pairs with none; a frame the baseline missed is left out."""
    from pipeline.specs import SweepSetting

    def result(flight: str, errors: dict) -> S.SettingResult:
        return S.SettingResult(None, errors, flight)  # type: ignore[arg-type]

    jobs = [S.Job(SweepSetting(n), 0, None, "", "") for n in ("ref", "same", "higher")]  # type: ignore[arg-type]
    ref = result("a", {0: (1.0, 0.5, 0.8), 1: (2.0, 1.0, 1.5)})
    same = result("a", {0: (2.0, 1.0, 0.8), 1: (4.0, 2.0, 1.5), 2: (9.0, 9.0, 1.0)})
    higher = result("b", {0: (1.0, 1.0, 1.0), 1: (1.0, 1.0, 1.0)})
    got = {r.setting: r for r in S.baseline_ratios(jobs, [ref, same, higher], "ref")}
    assert got["same"].ratio is not None and got["same"].ratio.n == 2
    assert got["same"].ratio.ratio == pytest.approx(2.0)
    assert got["same"].render_ratio is not None and got["same"].render_ratio.ratio == pytest.approx(
        2.0
    )
    assert got["higher"].ratio is None and got["higher"].render_ratio is None


@pytest.mark.parametrize(
    "change, message",
    [
        ({"sweep": {**TINY["sweep"], "preset": "ultra"}}, "ultra"),
        ({"sweep": {**TINY["sweep"], "seeds": []}}, "seeds"),
        ({"sweep": {**TINY["sweep"], "bogus": 1}}, "sweep.bogus: unknown key"),
        ({"settings": []}, "at least one setting"),
        ({"settings": [{"name": "a", "set": {}}, {"name": "A", "set": {}}]}, "share a name"),
        ({"settings": [{"name": "x", "set": {"camera": {"readout_ms": -1}}}]}, "readout_ms"),
        ({"settings": [{"name": "x", "set": {"kamera": {}}}]}, "settings[0] (x): kamera"),
        ({"settings": [{"name": "x", "sett": {}}]}, "sett"),
        ({"sweep": {**TINY["sweep"], "baseline": "bse"}}, "sweep.baseline: 'bse' is not a setting"),
    ],
)
def test_bad_sweep_file_is_one_line_exit_2_nothing_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], change: dict, message: str
) -> None:
    f = write(tmp_path, {**TINY, **change})
    out = tmp_path / "out"
    assert cli_main(["sweep", "--config", str(f), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err, err
    assert not out.exists()


@pytest.mark.bpy
@pytest.mark.slow
def test_tiny_sweep_end_to_end_then_a_rerun_renders_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    tiny = {**TINY, "sweep": {**TINY["sweep"], "baseline": "base"}}
    f = write(tmp_path, tiny)
    out = tmp_path / "out"
    csv_path = S.run_sweep(f, out, progress=False)
    rows = list(csv.DictReader(csv_path.open()))
    assert [r["setting"] for r in rows] == ["base", "JPEG 40", "exposure 4 ms", "ideal"]
    assert len(list((out / "renders").iterdir())) == 3  # JPEG reuses the base render
    for r in rows:
        assert float(r["detection_rate"]) >= 0.75  # 4 frames of 320 × 180
        assert 0.0 < float(r["pnp_position_rms_mm"]) < 20.0
        assert float(r["render_s_per_frame"]) > 0.0 and float(r["render_rss_mib"]) > 0.0
    assert rows[0]["render_key"] == rows[1]["render_key"] != rows[2]["render_key"]
    assert rows[0]["pnp_position_rms_mm"] != rows[1]["pnp_position_rms_mm"]  # JPEG 40 changed it
    # the ideal image: no path-tracing noise, its corners where the truth projects them
    assert float(rows[3]["corner_rms_px"]) < min(0.05, float(rows[0]["corner_rms_px"]))
    assert abs(float(rows[3]["scale_error_pct"])) < 0.02
    for name in ("report.md", "sweep.yaml", "plots/accuracy.png", "plots/cost.png"):
        assert (out / name).stat().st_size > 0, name
    report = (out / "report.md").read_text()
    assert "| exposure 4 ms |" in report
    # each setting against the baseline on the frames both found: all 4 here, so the ratio is
    # the rows' ratio; the same frames with JPEG's blocks on them, and the ideal image's
    against = report.split("## Against `base`")[1].split("![")[0]
    pnp = {r["setting"]: float(r["pnp_position_rms_mm"]) for r in rows}
    r_by = {r["setting"]: r for r in rows}
    for name in ("JPEG 40", "exposure 4 ms", "ideal"):
        cells = [c.strip() for c in against.split(f"| {name} |")[1].split("\n")[0].split("|")]
        assert cells[0] == "4" and float(cells[1]) == pytest.approx(pnp[name], abs=0.006)
        assert float(cells[3]) == pytest.approx(pnp[name] / pnp["base"], abs=0.006)
        lo, hi = map(float, cells[4].split("-"))
        assert lo <= float(cells[3]) <= hi
        render = float(r_by[name]["pnp_render_rms_mm"]) / float(r_by["base"]["pnp_render_rms_mm"])
        assert float(cells[7]) == pytest.approx(render, abs=0.006)
    # the model's floor (the flat print's pose from the true corners: the calibration's error)
    # is the flight's, whatever the render; each frame's three errors are a triangle's sides
    assert (
        len({r["pnp_floor_rms_mm"] for r in rows}) == 1 and float(rows[0]["pnp_floor_rms_mm"]) > 0
    )
    for run in (out / "settings").iterdir():
        for to_truth, to_floor, floor in yaml.safe_load(
            (run / "sweep-setting.yaml").read_text())["pnp_position_error_m"].values():  # fmt: skip
            assert abs(to_truth - floor) <= to_floor + 1e-12 <= to_truth + floor + 2e-12
    jpeg_run = out / "settings" / "jpeg-40-seed0"
    assert (
        yaml.safe_load((jpeg_run / "config.yaml").read_text())["config"]["imaging"]["jpeg_quality"]
        == 40
    )
    before = csv_path.read_bytes()

    def no_render(*a: object, **k: object) -> None:
        raise AssertionError("the rerun rendered")

    def no_evaluate(*a: object, **k: object) -> None:
        raise AssertionError("the rerun evaluated")

    monkeypatch.setattr(S, "launch_renderer", no_render)
    monkeypatch.setattr(S, "evaluate", no_evaluate)
    assert S.run_sweep(f, out, progress=False).read_bytes() == before
    # growing the sweep renders only what is new: a setting sharing the base render
    grown = {**tiny, "settings": [*TINY["settings"], {"name": "ISO 800", "set": {
        "imaging": {"shot_noise": True, "read_noise_e": 2.5, "iso": 800.0}}}]}  # fmt: skip
    monkeypatch.undo()
    monkeypatch.setattr(S, "launch_renderer", no_render)
    rows = list(csv.DictReader(S.run_sweep(write(tmp_path, grown), out, progress=False).open()))
    assert rows[-1]["setting"] == "ISO 800" and rows[-1]["render_key"] == rows[0]["render_key"]


@pytest.mark.parametrize("path", sorted(CONFIG_DIR.glob("sweep*.yaml")), ids=lambda p: p.stem)
def test_every_committed_sweep_file_resolves(path: Path) -> None:
    """Each sweep file in configs/ names keys the config has, and settings of distinct names
    and configs (a key renamed or removed breaks a file no run would otherwise try)."""
    jobs = S.resolve_jobs(load_sweep_spec(path), path.name)
    assert jobs and len({j.name for j in jobs}) == len(jobs)
    assert len({(j.config_hash, j.setting.renderer, j.seed) for j in jobs}) == len(jobs)
