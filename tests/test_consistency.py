"""The consistency stage: the ekf's NEES averaged over seeds, against the χ² interval."""

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

from pipeline import metrics as M
from pipeline.stages.consistency import consistency, summarise

pytestmark = pytest.mark.slow


def short(cfg, seconds=3.0):
    """``cfg`` with 3 s hover and random-start flights."""
    trajs = {
        k: dataclasses.replace(t, duration_s=seconds) if k in ("hover", "random") else t
        for k, t in cfg.trajectories.items()
    }
    return dataclasses.replace(cfg, trajectories=trajs)


def test_the_average_is_over_runs_at_each_step_and_its_interval_narrows_with_them():
    rng = np.random.default_rng(0)
    runs = [
        {b: rng.chisquare(d, 400) for b, d in (("position", 3), ("attitude", 3), ("pose", 6))}
        | {"position_error_m": np.ones(400), "attitude_error_rad": np.ones(400)}
        for _ in range(25)
    ]
    s = summarise(runs)
    assert s["runs"] == 25 and s["steps"] == 400
    assert s["pose"]["interval"] == pytest.approx(list(M.chi2_interval(6, 25, 0.95)))
    assert s["pose"]["interval"][1] - s["pose"]["interval"][0] < 4.0  # one run's: 1.2-14.4
    assert 5.5 < s["pose"]["mean"] < 6.5 and s["pose"]["frac_in_interval"] > 0.85
    assert np.allclose(s["pose"]["average_per_step"], np.mean([r["pose"] for r in runs], axis=0))
    over = summarise([{**r, "pose": 2 * r["pose"]} for r in runs])  # a covariance half too small
    assert over["pose"]["frac_in_interval"] < 0.05
    assert s["position_rms_m"] == pytest.approx(1.0)


def test_consistency_runs_both_trajectories_writes_its_report_and_resumes(cfg, tmp_path):
    c = short(cfg)
    doc = consistency(tmp_path, c, 2, "synthetic", "fast", progress=False)
    for traj in ("hover", "random"):
        r = doc["trajectories"][traj]
        assert r["runs"] == 2 and r["steps"] == 301
        for block, dof in (("position", 3), ("attitude", 3), ("pose", 6)):
            assert r[block]["dof"] == dof and np.isfinite(r[block]["mean"])
            assert r[block]["interval"] == pytest.approx(list(M.chi2_interval(dof, 2, 0.95)))
        assert (tmp_path / f"{traj}-seed1" / "config.yaml").is_file()
    assert doc["conditions"] == c.conditions() and doc["noise_scale"] == 1.0
    first = (tmp_path / "consistency.json").read_bytes()
    assert json.loads(first)["seeds"] == [0, 1]
    assert (tmp_path / "consistency.png").read_bytes().startswith(b"\x89PNG")
    assert "| hover (2 runs) | pose | 6 |" in (tmp_path / "consistency.md").read_text()
    # a rerun flies nothing again and gives the same numbers; another tuning shares the flights
    mtime = (tmp_path / "hover-seed0" / "config.yaml").stat().st_mtime_ns
    consistency(tmp_path, c, 2, "synthetic", "fast", progress=False)
    assert (tmp_path / "consistency.json").read_bytes() == first
    loud = dataclasses.replace(
        c, estimators=dataclasses.replace(
            c.estimators, ekf=dataclasses.replace(c.estimators.ekf, noise_scale=2.0)
        ),
    )  # fmt: skip
    wide = consistency(tmp_path, loud, 2, "synthetic", "fast", progress=False)
    assert (tmp_path / "hover-seed0" / "config.yaml").stat().st_mtime_ns == mtime
    assert (tmp_path / "consistency-noise-x2.json").is_file()
    assert (
        wide["trajectories"]["hover"]["attitude"]["mean"]
        < (doc["trajectories"]["hover"]["attitude"]["mean"])
    )  # twice the noise figures: a wider covariance


def test_bad_arguments_are_one_line_errors(tmp_path):
    for args, msg in (
        (["--seeds", "1"], "at least 2 runs"),
        (["--noise-scale", "0"], "must be positive"),
        (["--noise-scale", "inf"], "must be positive"),
        (["--vision", "x"], "invalid choice"),
    ):
        r = subprocess.run(
            [sys.executable, "-m", "pipeline", "consistency", "--out", str(tmp_path / "c"), *args],
            capture_output=True, text=True, timeout=120,
        )  # fmt: skip
        assert r.returncode != 0 and msg in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_each_seed_is_calibrated_on_its_own_views_unless_shared(cfg):
    """``--calibration per-seed`` (the default) gives seed s its own calibration: other views
    (``vision.calibration.seed = s``) and so another cache key; ``shared`` gives every seed
    the config's one. The run's seed is s either way."""
    from pipeline.files.calibration_file import calibration_key
    from pipeline.stages.consistency import seed_config
    from pipeline.vision.calibration import calibration_views

    own = [seed_config(cfg, s, "per-seed") for s in range(3)]
    assert [c.seed for c in own] == [0, 1, 2]
    assert len({calibration_key(c, "fast", False) for c in own}) == 3
    v0, v1 = (calibration_views(c, 640, 360) for c in own[:2])
    assert not np.allclose(v0[0], v1[0])  # other views, not only another name
    shared = [seed_config(cfg, s, "shared") for s in range(3)]
    assert {calibration_key(c, "fast", False) for c in shared} == {
        calibration_key(cfg, "fast", False)
    }
    assert [c.seed for c in shared] == [0, 1, 2]


@pytest.mark.parametrize("calibration", ["per-seed", "shared"])
def test_frames_are_detected_with_the_seeds_calibration_made_first(
    cfg, tmp_path, monkeypatch, calibration
):
    """With rendered frames each seed is calibrated (its own views, or the shared ones) before
    its frames are rendered, and the board is detected with that file's K: a seed whose
    calibration was not in the cache once fell back to the exported exact K (2026-12-25). The
    calibration here stops the run: what it was asked for is the point."""
    import pipeline.stages.consistency as C
    from pipeline.files.calibration_file import calibration_key

    asked: list[str] = []

    class Stop(Exception):
        pass

    def calibrate(run_cfg, preset, *, cache_dir):
        asked.append(calibration_key(run_cfg, preset, False))
        raise Stop

    def render(*a, **k):
        raise AssertionError("rendered before calibrating")

    monkeypatch.setattr(C, "calibrate", calibrate)
    monkeypatch.setattr(C, "launch_renderer", render)
    c = short(cfg, 0.3)
    for seed in (1, 2):
        with pytest.raises(Stop):
            C.run_seed(tmp_path, c, "hover", seed, "frames", "fast", tmp_path / "cal", calibration)
    own = [calibration_key(C.seed_config(c, s, calibration), "fast", False) for s in (1, 2)]
    assert asked == own
    assert (len(set(asked)) == 2) == (calibration == "per-seed")
