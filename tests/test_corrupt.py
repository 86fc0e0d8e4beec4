"""Corrupt inputs, numerical faults and end-to-end determinism.

- Corrupt run files (NaN, a missing column, unsorted timestamps, truncated or garbage frames,
  frames of the wrong size, a truncated linear EXR) give a one-line error naming the file, or,
  where the pipeline can go on (a bad frame), a recorded skip and the same result for the rest.
- A flight that leaves the model (falls, tumbles, spins, NaN) stops with a clear message and
  writes nothing.
- Two full runs with the same seed (simulate → render → evaluate) give identical directories.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pipeline.cli import main as cli_main
from pipeline.dynamics import State
from pipeline.files.rundir import RunPaths
from pipeline.files.visionfiles import poses_path
from pipeline.flight import divergence
from pipeline.geometry import euler321_to_quat
from tests.test_faults import PY, digest, run_ok

# one worker runs the file under pytest-xdist: the rendered run is made once, not once a worker
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("corrupt")]

SMALL = {"sim": {"altitude_m": 1.6},  # squares ≈ 25 px at 320 × 180: the board is found
         "render": {"presets": {"test": {"samples": 2}}},
         "vision": {"calibration": {"n_images": 20}}}  # (not the paper's 70)  # fmt: skip


def _cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, list[str]]:
    code = cli_main(argv)
    return code, [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("error")]


@pytest.fixture(scope="module")
def rendered(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny rendered, developed and detected run (6 frames)."""
    import yaml

    d = tmp_path_factory.mktemp("corrupt")
    (d / "small.yaml").write_text(yaml.safe_dump(SMALL))
    run_ok([*PY, "simulate", "--traj", "hover", "--run", "run", "--duration", "0.5",
            "--config", "small.yaml"], d)  # fmt: skip
    run_ok([*PY, "render", "--run", "run", "--preset", "test", "--no-progress"], d)
    run_ok([*PY, "detect", "--run", "run", "--no-progress"], d)
    return d / "run"


def _copy(run: Path, tmp: Path) -> Path:
    shutil.copytree(run, tmp / "run")
    return tmp / "run"


@pytest.mark.parametrize(
    ("rel", "edit", "message"),
    [
        ("mav0/imu0/data.csv", lambda t: t.replace(t.splitlines()[5].split(",")[3], "nan", 1),
         "non-finite value"),
        ("mav0/imu0/data.csv", lambda t: "\n".join(
            [t.splitlines()[0], *reversed(t.splitlines()[1:])]) + "\n", "not sorted"),
        ("mav0/state_groundtruth_estimate0/data.csv", lambda t: "\n".join(
            ",".join(ln.split(",")[:-1]) for ln in t.splitlines()) + "\n", "columns"),
        ("mav0/gps0/data.csv", lambda t: t.replace(t.splitlines()[2].split(",")[1], "inf", 1),
         "non-finite value"),
        ("mav0/mag0/data.csv", lambda t: t[: len(t) // 2], "columns, expected 4"),
        ("mav0/mag0/data.csv", lambda t: "\n".join(t.splitlines()[:20]) + "\n",
         "timestamps differ"),
        ("mav0/cam0/data.csv", lambda t: t.replace("\n0,", "\nzero,", 1), "bad timestamp"),
    ],
    ids=["imu nan", "imu unsorted", "gt missing column", "gps inf", "mag torn line",
         "mag cut short", "frame index"],
)  # fmt: skip
def test_a_corrupt_run_file_is_one_line_naming_it(rendered, tmp_path, capsys, rel, edit, message):
    run = _copy(rendered, tmp_path)
    path = run / rel
    path.write_text(edit(path.read_text()))
    stage = ["detect", "--run", str(run)] if "cam0" in rel else [
        "evaluate", "--run", str(run), "--vision", "none", "--no-plots"]  # fmt: skip
    code, errors = _cli(stage, capsys)
    assert code == 2 and len(errors) == 1, errors
    assert str(path) in errors[0] and message in errors[0], errors
    assert not (run / "metrics.json").exists()


def test_bad_frames_are_recorded_skips_and_the_rest_is_unchanged(rendered, tmp_path, capsys):
    import cv2

    run = _copy(rendered, tmp_path)
    frames = sorted((run / "mav0" / "cam0" / "data").glob("*.png"), key=lambda p: int(p.stem))
    frames[1].write_bytes(frames[1].read_bytes()[:300])  # truncated
    frames[2].write_bytes(bytes(range(256)) * 16)  # garbage
    img = cv2.imread(str(frames[3]))
    cv2.imwrite(str(frames[3]), cv2.resize(img, (160, 90)))  # the wrong size
    frames[4].unlink()  # missing
    code, errors = _cli(["detect", "--run", str(run), "--no-progress"], capsys)
    assert code == 0, errors
    good = _rows(poses_path(RunPaths(rendered)))
    got = _rows(poses_path(RunPaths(run)))
    reasons = [got[int(f.stem)][2] for f in frames[1:5]]
    assert reasons == ["corrupt_frame", "corrupt_frame", "corrupt_frame", "missing_frame"]
    assert good[int(frames[5].stem)][2] == "ok"
    for f in (frames[0], frames[5]):  # the rest: the intact run's rows (frame 5 is found
        a, b = got[int(f.stem)], good[int(f.stem)]  # without the lost frame's prior: the
        assert a[:4] == b[:4]  # same pose to 1 µm: 3 orders below its noise)
        np.testing.assert_allclose(np.array(a[4:], float), np.array(b[4:], float), atol=1e-6)


def _rows(path: Path) -> dict[int, list[str]]:
    lines = [ln.split(",") for ln in path.read_text().splitlines() if not ln.startswith("#")]
    return {int(r[0]): r for r in lines}


def test_a_truncated_linear_exr_is_one_line_naming_it(rendered, tmp_path, capsys) -> None:
    run = _copy(rendered, tmp_path)
    exr = sorted((run / "mav0" / "cam0" / "linear").glob("*.exr"))[2]
    exr.write_bytes(exr.read_bytes()[:100])
    before = {p: p.read_bytes() for p in (run / "mav0" / "cam0" / "data").glob("*.png")}
    code, errors = _cli(["develop", "--run", str(run), "--no-progress"], capsys)
    assert code == 2 and len(errors) == 1 and str(exr) in errors[0], errors
    assert {p: p.read_bytes() for p in before} == before  # no frame developed half-way


# ---------------------------------------------------------------------------------------------
# Numerical faults


def _state(p=(0.0, 0.0, 3.0), v=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0), w=(0.0, 0.0, 0.0)):
    return State(np.array(p, float), np.array(v, float), euler321_to_quat(*rpy),
                 np.array(w, float))  # fmt: skip


@pytest.mark.parametrize(
    ("state", "why"),
    [
        (_state(), None),
        (_state(rpy=(1.2, 0.3, 2.0)), None),  # steep, not upside down
        (_state(p=(0.0, np.nan, 3.0)), "non-finite"),
        (_state(w=(np.inf, 0.0, 0.0)), "non-finite"),
        (_state(p=(0.0, 0.0, -0.1)), "below the ground"),
        (_state(rpy=(2.0, 0.0, 0.0)), "upside down"),
        (_state(v=(150.0, 0.0, 0.0)), "out of bounds"),
        (_state(p=(2000.0, 0.0, 3.0)), "out of bounds"),
        (_state(w=(0.0, 0.0, 300.0)), "spinning"),
    ],
)  # fmt: skip
def test_divergence_names_why(state: State, why: str | None) -> None:
    got = divergence(state)
    assert (got is None) if why is None else (got is not None and why in got), got


@pytest.mark.parametrize(
    ("overlay", "why"),
    [
        # thrust-to-weight 1.03: the motors saturate and it falls
        ("{vehicle: {motor_force_max_N: 2.6}, controller: {kind: classical}}", "fell"),
        ("{controller: {kind: classical, lqr: {r_force: 1.0e-9, q_angle: 1.0e+9}}}", "tumbled"),
    ],
    ids=["motors saturated: it falls", "an unstable controller tumbles"],
)
def test_a_diverging_flight_stops_with_a_message_and_writes_nothing(tmp_path, overlay, why):
    (tmp_path / "bad.yaml").write_text(overlay + "\n")
    proc = subprocess.run([*PY, "simulate", "--traj", "random", "--run", "run", "--duration",
                           "10", "--config", "bad.yaml"], cwd=tmp_path, capture_output=True,
                          text=True)  # fmt: skip
    errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("error: ")]
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr[-2000:]
    assert len(errors) == 1 and why in errors[0] and "diverged at t =" in errors[0], errors
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.yaml"]


# ---------------------------------------------------------------------------------------------
# Determinism end to end


@pytest.mark.bpy
def test_a_start_below_the_ground_is_refused(tmp_path: Path) -> None:
    proc = subprocess.run([*PY, "simulate", "--traj", "random", "--run", "run", "--seed", "5",
                           "--duration", "1"], cwd=tmp_path, capture_output=True,
                          text=True)  # fmt: skip
    assert proc.returncode == 0, proc.stderr  # at 3 m the ±2.5 m start stays above it
    (tmp_path / "low.yaml").write_text("sim: {altitude_m: 1.6}\n")
    proc = subprocess.run([*PY, "simulate", "--traj", "random", "--run", "low", "--seed", "5",
                           "--duration", "1", "--config", "low.yaml"], cwd=tmp_path,
                          capture_output=True, text=True)  # fmt: skip
    assert proc.returncode == 2 and "starts outside the model: below the ground" in proc.stderr
    assert not (tmp_path / "low").exists()


@pytest.mark.bpy
def test_two_full_runs_with_one_seed_are_identical(tmp_path: Path, monkeypatch) -> None:
    import yaml

    dirs = []
    for name in ("a", "b"):  # the stages as the command line runs them (Blender: a process)
        d = tmp_path / name
        d.mkdir()
        monkeypatch.chdir(d)
        start = {"trajectories": {"random": {"position_range_m": 0.3}}}  # above the ground
        (d / "small.yaml").write_text(yaml.safe_dump({**SMALL, **start}))
        for argv in (
            ["simulate", "--traj", "random", "--run", "run", "--duration", "0.3", "--seed", "5",
             "--config", "small.yaml"],
            ["render", "--run", "run", "--preset", "test", "--no-progress"],
            ["calibrate", "--preset", "test", "--synthetic", "--config", "small.yaml",
             "--cache", "calib", "--out", "calibration.yaml"],
            ["evaluate", "--run", "run", "--vision", "frames", "--calibration",
             "calibration.yaml"],
        ):  # fmt: skip
            assert cli_main(argv) == 0, argv
        dirs.append(d / "run")
    a, b = (digest(x) for x in dirs)
    assert len(a) > 20 and a == b


@pytest.mark.bpy
def test_a_run_from_another_world_gets_its_world_the_renderer_refuses_a_wrong_one(
    tmp_path: Path,
) -> None:
    """The renderer given a world built for another config refuses before rendering (one
    line naming the key); ``pipeline render`` builds the run's own world beside it and renders."""
    from pipeline.stages.common import bpy_env

    (tmp_path / "sun.yaml").write_text("world: {sun_elevation_deg: 30.0}\n")
    run_ok([*PY, "simulate", "--traj", "hover", "--run", "run", "--duration", "0.2",
            "--config", "sun.yaml"], tmp_path)  # fmt: skip
    proc = subprocess.run([sys.executable, "-m", "blender.render", "--run", "run", "--preset",
                           "test", "--no-progress"], cwd=tmp_path, capture_output=True,
                          text=True, env=bpy_env())  # fmt: skip
    errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("error: ")]
    assert proc.returncode == 2 and len(errors) == 1, proc.stderr[-2000:]
    assert "world.sun_elevation_deg = 55.0" in errors[0] and "30.0" in errors[0], errors
    assert not list((tmp_path / "run" / "mav0" / "cam0").glob("data/*.png"))
    run_ok([*PY, "render", "--run", "run", "--preset", "test", "--no-progress"], tmp_path)
    assert len(list((tmp_path / "worlds").glob("*.blend"))) == 1
    assert len(list((tmp_path / "run" / "mav0" / "cam0").glob("data/*.png"))) == 3


def test_a_world_or_render_record_of_an_older_version(tmp_path: Path) -> None:
    """A world whose build record holds a board key the config no longer has is refused in one
    line naming it (it was a KeyError); a render record written before a preset key was added
    at its default still resumes, one of another preset does not."""
    import yaml

    from pipeline.config import load_config
    from pipeline.configio import to_plain
    from pipeline.errors import InputError
    from pipeline.files.renderplan import check_scene_record, plan_render, write_pose_run
    from pipeline.files.world import world_inputs

    cfg = load_config()
    run = tmp_path / "run"
    write_pose_run(run, cfg, np.zeros((1, 3)) + [0.0, 0.0, 3.0], np.array([[0.0, 1.0, 0.0, 0.0]]),
                   cycles_seed=1)  # fmt: skip
    plan = plan_render(run, "test")
    world = {**world_inputs(cfg), "board": {**to_plain(cfg.board), "texture_px_per_square": 0}}
    with pytest.raises(
        InputError, match=r"board\.texture_px_per_square = 0 where the run has None"
    ):
        check_scene_record(plan, world)
    record = dict(plan.record)
    record["preset"] = {k: v for k, v in record["preset"].items()
                        if k not in ("denoiser_prefilter", "denoiser_quality")}  # fmt: skip
    (run / "mav0/cam0/render.yaml").write_text(yaml.safe_dump(record))
    plan.frames[0].png.parent.mkdir(parents=True, exist_ok=True)
    plan.frames[0].png.write_bytes(b"")
    plan_render(run, "test")  # resumes
    record["preset"]["samples"] += 1
    (run / "mav0/cam0/render.yaml").write_text(yaml.safe_dump(record))
    with pytest.raises(InputError, match="partly rendered"):
        plan_render(run, "test")


def test_a_run_rendered_before_the_preset_rename_resumes(tmp_path: Path) -> None:
    """A run whose stored config names its default preset ``render.quality`` and whose render
    record names the preset ``quality`` (before both became ``preset``/``preset_name``) resumes:
    its finished frame is done; under another preset it is refused, naming the old one."""
    import yaml

    from pipeline.config import load_config
    from pipeline.errors import InputError
    from pipeline.files.renderplan import plan_render, write_pose_run

    run = tmp_path / "run"
    write_pose_run(run, load_config(), np.zeros((2, 3)) + [0.0, 0.0, 3.0],
                   np.array([[0.0, 1.0, 0.0, 0.0]] * 2), cycles_seed=1)  # fmt: skip
    stored = yaml.safe_load((run / "config.yaml").read_text())
    stored["config"]["render"]["quality"] = stored["config"]["render"].pop("preset")
    (run / "config.yaml").write_text(yaml.safe_dump(stored))
    plan = plan_render(run, "test")
    old = {("quality" if k == "preset_name" else k): v for k, v in plan.record.items()}
    (run / "mav0/cam0/render.yaml").write_text(yaml.safe_dump(old))
    first = plan.frames[0]
    for path in (first.png, first.exr, first.linear):
        if path is None:
            continue
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(b"")
    (run / "mav0/cam0/render.csv").write_text(
        f"{first.timestamp_ns},1.0,4,{first.cycles_seed},1,1.0\n"
    )
    assert list(plan_render(run, "test").done) == [first.timestamp_ns]
    old["quality"] = "fast"
    (run / "mav0/cam0/render.yaml").write_text(yaml.safe_dump(old))
    with pytest.raises(InputError, match="partly rendered with preset 'fast'"):
        plan_render(run, "test")


@pytest.mark.parametrize(
    ("content", "expected"),
    [
        (None, None),  # no file: None, strict or not
        (b"stamp: {code: abc}\nrow: [1, 2]\n", {"stamp": {"code": "abc"}, "row": [1, 2]}),
        (b"", {}),  # empty: an empty mapping
        (b"stamp: [unclosed\n", "malformed"),  # not YAML
        (b"- a list\n- not a mapping\n", "malformed"),
        (b"\xff\xfe\x00binary", "not a text file"),
    ],
)
def test_a_record_file_reads_as_its_mapping_or_none(tmp_path, content, expected) -> None:
    """``read_record``: missing → None; a mapping → it; corrupt → None, or with ``strict`` one
    InputError line naming the file."""
    from pipeline.errors import InputError
    from pipeline.files.rundir import read_record

    path = tmp_path / "stamp.yaml"
    if content is not None:
        path.write_bytes(content)
    if not isinstance(expected, str):
        assert read_record(path) == expected
        assert read_record(path, strict=True) == expected
        return
    assert read_record(path) is None
    with pytest.raises(InputError, match=expected) as e:
        read_record(path, strict=True, what="setting stamp")
    assert str(path) in str(e.value) and "\n" not in str(e.value)
    if expected == "malformed":
        assert str(e.value) == f"{path}: malformed setting stamp"
