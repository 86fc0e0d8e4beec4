"""The evaluate stage end to end, and its bad-input cases (clear message, nothing half-written)."""

from __future__ import annotations

import json
import shutil

import cv2
import numpy as np
import pytest

from pipeline.camera import T_B_C, camera_pose, intrinsics
from pipeline.cli import main
from pipeline.errors import InputError
from pipeline.files.rundir import RunPaths, read_cam_index, read_groundtruth
from pipeline.files.tum import read_tum
from pipeline.stages.evaluate import evaluate
from pipeline.stages.simulate import simulate
from pipeline.vision.synthetic import draw_frame


@pytest.fixture(scope="module")
def base_run(tmp_path_factory, cfg):
    d = tmp_path_factory.mktemp("evaluate") / "hover"
    simulate(cfg, "hover", d, 3.0, progress=False)
    return d


@pytest.fixture
def run(base_run, tmp_path):
    d = tmp_path / "run"
    shutil.copytree(base_run, d)
    return d


def report_files(d):
    return [p for p in ("metrics.json", "report.md") if (d / p).exists()]


def record_titles(monkeypatch) -> dict[str, str]:
    """{PNG name: every title of its figure}, filled as the evaluate stage saves its figures."""
    from pipeline.report import plots

    titles: dict[str, str] = {}
    save = plots.save_figure

    def record(fig, path):
        texts = [fig.get_suptitle()] + [ax.get_title() for ax in fig.axes]
        titles[path.name] = "\n".join(t for t in texts if t)
        save(fig, path)

    monkeypatch.setattr(plots, "save_figure", record)
    return titles


@pytest.mark.slow
def test_evaluate_synthetic_vision_writes_everything(run, monkeypatch):
    titles = record_titles(monkeypatch)
    res = evaluate(run, vision="synthetic", progress=False, name="flight-7")
    assert set(res.evaluation.methods) == {"conventional", "hybrid", "ekf", "gps_ekf"}
    doc = json.loads((run / "metrics.json").read_text())
    assert doc["vision"]["source"] == "synthetic" and doc["vision"]["detection_rate"] == 1.0
    ekf = doc["methods"]["ekf"]
    assert ekf["n_matched"] == ekf["n_groundtruth"] == 301
    assert ekf["position_paper"]["mean"] < 0.05  # < 5 mm, in 1e-1 m
    assert ekf["nees"]["pose"]["dof"] == 6
    report = (run / "report.md").read_text()
    assert "SYNTHETIC" in report and "Table III" in report
    assert (run / "plots" / "position_error_xyz.png").is_file()
    assert (run / "plots" / "top_view.png").is_file()
    assert (run / "vision" / "synthetic_poses.csv").is_file()
    assert not (run / "vision" / "poses.csv").exists()
    # Every figure is titled by the run and its conditions, none by an estimator.
    assert set(titles) == {"position_error_xyz.png", "top_view.png"}
    for png, title in titles.items():
        assert title.startswith("run flight-7: hover flight, 3 s, seed "), png
        assert "vision: synthetic" in title and "wind" in title, png
        assert not any(m in title for m in res.evaluation.methods), (png, title)
    # The TUM files round-trip to the estimate.
    t, p, _ = read_tum(run / "estimates" / "ekf.tum")
    assert np.array_equal(t, res.evaluation.methods["ekf"].estimate.timestamps_ns)
    assert np.array_equal(p, res.evaluation.methods["ekf"].estimate.p_W)
    gt = read_groundtruth(RunPaths(run))
    tg, pg, _ = read_tum(run / "estimates" / "groundtruth.tum")
    assert np.array_equal(tg, gt.timestamps_ns) and np.array_equal(pg, gt.p_W)


def test_run_without_frames_skips_vision_clearly(run, capsys):
    assert main(["evaluate", "--run", str(run), "--no-plots"]) == 0
    out = capsys.readouterr().out
    assert "no rendered frames" in out and "vision skipped" in out
    doc = json.loads((run / "metrics.json").read_text())
    assert set(doc["methods"]) == {"conventional", "gps_ekf"}


def test_board_never_visible_is_reported_not_fatal(run):
    rows = ["#timestamp [ns],found,reason,detect_ms,pnp_ms,n_corners,reproj_rms_px,"
            "p_WB_x [m],p_WB_y [m],p_WB_z [m],q_WB_w [],q_WB_x [],q_WB_y [],q_WB_z []"]  # fmt: skip
    for t in read_cam_index(RunPaths(run).cam)[0]:
        rows.append(f"{t},0,no_board,99.0,nan,0,nan,nan,nan,nan,nan,nan,nan,nan")
    (run / "vision").mkdir()
    (run / "vision" / "poses.csv").write_text("\n".join(rows) + "\n")
    res = evaluate(run, progress=False, plots=False)
    assert any("never found" in n for n in res.evaluation.notes)
    h, c = (
        res.evaluation.methods["hybrid"].estimate,
        res.evaluation.methods["conventional"].estimate,
    )
    assert np.array_equal(h.p_W, c.p_W)
    assert res.evaluation.timing_ms["image_detection_ms"] == pytest.approx(99.0)
    assert "never found" in (run / "report.md").read_text()


@pytest.mark.parametrize("kind", ["unsorted", "duplicate"])
def test_bad_imu_timestamps_refused_nothing_written(run, kind, capsys):
    imu = run / "mav0" / "imu0" / "data.csv"
    lines = imu.read_text().splitlines()
    if kind == "unsorted":
        lines[5], lines[6] = lines[6], lines[5]
    else:
        lines[6] = lines[5]
    imu.write_text("\n".join(lines) + "\n")
    assert main(["evaluate", "--run", str(run), "--vision", "synthetic"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1
    assert ("not sorted" in err) if kind == "unsorted" else ("duplicate" in err)
    assert report_files(run) == [] and not (run / "estimates").exists()


def test_missing_run_and_malformed_poses(tmp_path, run):
    with pytest.raises(InputError, match="not found"):
        evaluate(tmp_path / "nope", progress=False)
    (run / "vision").mkdir()
    (run / "vision" / "poses.csv").write_text("#timestamp [ns],found\n0,1\n")
    with pytest.raises(InputError, match="expected header"):
        evaluate(run, progress=False)
    assert report_files(run) == []


def write_drawn_frames(cfg, run, size=(640, 360), corrupt=(), missing=()):
    """Frames drawn by the vision stage's synthetic renderer (board by homography)."""
    paths = RunPaths(run)
    gt = read_groundtruth(paths)
    K = intrinsics(cfg.camera, *size).K
    rng = np.random.default_rng(5)
    paths.cam_frames.mkdir(parents=True, exist_ok=True)
    for j, t in enumerate(read_cam_index(paths.cam)[0]):
        k = int(np.searchsorted(gt.timestamps_ns, t))
        T_W_C = camera_pose(gt.p_W[k], gt.q_WB[k], T_B_C(cfg.camera))
        if j in missing:
            continue
        f = paths.frame(int(t))
        if j in corrupt:
            f.write_bytes(b"not a png")
            continue
        cv2.imwrite(str(f), draw_frame(K, T_W_C, cfg.board, *size, rng))


@pytest.mark.slow
def test_evaluate_detects_on_frames_with_corrupt_and_missing_ones(cfg, run):
    write_drawn_frames(cfg, run, corrupt={3}, missing={7})
    res = evaluate(run, progress=False, calib_cache=run / "no-cache")
    assert (
        res.evaluation.vision.source == "poses.csv" and "detected" in res.evaluation.vision.message
    )
    p = res.evaluation.vision.poses
    assert p is not None
    assert p.reason[3] == "corrupt_frame" and p.reason[7] == "missing_frame"
    assert p.n_found >= len(p.found) - 4
    ekf = res.evaluation.methods["ekf"].metrics
    assert ekf.position_paper.mean < 0.1  # < 1 cm on detected poses (3 s, 640 x 360)
    assert (run / "plots" / "contact_sheet.png").is_file()
    assert np.isfinite(res.evaluation.timing_ms["image_detection_ms"])


@pytest.mark.slow
def test_paper_reproduction_is_resumable(cfg, tmp_path):
    import dataclasses

    from pipeline.stages.paper import reproduce

    short = {k: dataclasses.replace(v, duration_s=2.0) for k, v in cfg.trajectories.items()}
    ev = dataclasses.replace(
        cfg.estimators.evaluation, paper_hover_episodes=1, paper_random_episodes=1
    )
    c = dataclasses.replace(
        cfg, trajectories=short, estimators=dataclasses.replace(cfg.estimators, evaluation=ev)
    )
    doc = reproduce(tmp_path / "paper", c, "fast", "synthetic", progress=False)
    assert doc["tables"]["hover"]["methods"]["ekf"]["n_samples"] == 201
    assert doc["tables"]["random"]["episodes"] == ["random-seed0"]
    report = (tmp_path / "paper" / "report.md").read_text()
    assert "Table III" in report and "Table IV" in report and "SYNTHETIC" in report
    stamp = (tmp_path / "paper" / "hover-seed0" / "metrics.json").stat().st_mtime_ns
    reproduce(tmp_path / "paper", c, "fast", "synthetic", progress=False)
    assert (tmp_path / "paper" / "hover-seed0" / "metrics.json").stat().st_mtime_ns == stamp
