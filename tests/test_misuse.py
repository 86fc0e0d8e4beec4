"""A corpus of command-line and config misuse, as a user would type it (``python -m ...``).

Every case must end in exactly one line ``error: ...`` on stderr, exit code 2, no traceback, and
leave the working directory and the inputs exactly as they were (nothing written). The
``python -m pipeline`` cases run in this process through :func:`pipeline.cli.main` (what
``python -m pipeline`` runs, a few ms each, stages that launch Blender launching it as ever);
one case per entry point (:data:`AS_A_PROCESS`) runs as its own process, as typed.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pipeline.cli import main as cli_main

ROOT = Path(__file__).resolve().parent.parent

#: config overlays, by name: each is wrong in one way
BAD_CONFIGS = {
    "yaml_syntax": "sim: {rate_hz: [100\n",
    "top_level_list": "- 1\n- 2\n",
    "unknown_top": "sime: {rate_hz: 100}\n",
    "misspelt_nested": "vehicle: {mas_kg: 1.0}\n",
    "misspelt_deep": "render: {presets: {fast: {sampels: 4}}}\n",
    "wrong_type": "sim: {rate_hz: fast}\n",
    "bool_for_int": "sim: {camera_every_n_steps: true}\n",
    "negative_mass": "vehicle: {mass_kg: -1.0}\n",
    "infinite": "vehicle: {mass_kg: .inf}\n",
    "nan": "sensors: {gps: {position_std_m: .nan}}\n",
    "not_positive_definite": "vehicle: {inertia_offdiag_kg_m2: [0.05, 0.0, 0.0]}\n",
    "gps_rate_not_dividing": "sensors: {gps: {rate_hz: 30.0}}\n",
    "preset_taller_than_sensor": "render: {presets: {fast: {height_px: 2000}}}\n",
    "ground_above_board": "world: {ground_offset_m: 0.0005}\n",
    "ground_in_the_backing": "world: {ground_offset_m: 0.004}\n",  # the 5 mm foam board's
    "unknown_backing": "board: {backing: plywood}\n",
    "flow_without_depth": "render: {presets: {fast: {flow: true, depth: false}}}\n",
    "passes_with_distortion": (
        "render: {presets: {fast: {normals: true}}}\n"
        "camera: {distortion_k1_k2_p1_p2_k3: [-0.1, 0.0, 0.0, 0.0, 0.0]}\n"
    ),
    "huge_duration": "trajectories: {hover: {duration_s: 1.0e+9}}\n",
    "tuple_length": "camera: {p_B_C_m: [0.0, 0.0]}\n",
    "unknown_turbulence": "disturbances: {wind: {turbulence: hurricane}}\n",
    "wind_not_a_vector": "disturbances: {wind: {mean_W_m_s: [1.0]}}\n",
    "negative_motor_lag": "disturbances: {motors: {time_constant_s: -0.01}}\n",
    "unknown_feedback": "controller: {feedback: psychic}\n",
    "negative_turn_on_bias": "sensors: {accel: {turn_on_bias_std: -0.1}}\n",
    "unknown_preset_default": "render: {preset: ultra}\n",
    "literal_choice": "controller: {kind: pid}\n",
    "sun_below_horizon": "world: {sun_position: clock, local_time: '23:30'}\n",
    "clock_not_a_date": "world: {sun_position: clock, date: '2026-02-30'}\n",
}


def _snapshot(*roots: Path) -> dict[str, tuple[int, int]]:
    """(size, mtime_ns) of every file and folder under ``roots``."""
    out = {}
    for root in roots:
        for p in [root, *root.rglob("*")]:
            st = p.stat()
            out[str(p)] = (st.st_size if p.is_file() else -1, st.st_mtime_ns)
    return out


@pytest.fixture(scope="module")
def corpus_dir(tmp_path_factory, hover_run) -> Path:
    """A folder with a simulated run, a copy with a corrupt IMU file, and bad input files."""
    d = tmp_path_factory.mktemp("misuse")
    shutil.copytree(hover_run(0.5), d / "run")
    shutil.copytree(d / "run", d / "bad_imu")
    imu = d / "bad_imu" / "mav0" / "imu0" / "data.csv"
    imu.write_text("\n".join(imu.read_text().splitlines()[:5]) + "\n1,2,3\n")
    garbage = bytes(range(256)) * 4
    for name, rel in (("bin_config", "config.yaml"), ("bin_poses", "vision/poses.csv"),
                      ("bin_cam", "mav0/cam0/data.csv"), ("bin_gt",
                      "mav0/state_groundtruth_estimate0/data.csv")):  # fmt: skip
        shutil.copytree(d / "run", d / name)
        (d / name / rel).parent.mkdir(parents=True, exist_ok=True)
        (d / name / rel).write_bytes(garbage)
    (d / "yaml_config_run").mkdir()
    (d / "yaml_config_run" / "config.yaml").write_text("run: [\n")
    for name, text in BAD_CONFIGS.items():
        (d / f"{name}.yaml").write_text(text)
    (d / "binary.yaml").write_bytes(bytes(range(256)) * 4)
    (d / "imaging_on.yaml").write_text("imaging: {enabled: true}\n")  # valid, but no linear frames
    (d / "garbage.npz").write_bytes(b"PK\x03\x04 not really a zip")
    (d / "garbage_calibration.yaml").write_text("fit: {K: [[1, 2], [3]]}\nresolution: [1]\n")
    (d / "a_file").write_text("not a directory\n")
    _bad_trajectories(d)
    return d


def _bad_trajectories(d: Path) -> None:
    """TUM and EuRoC pose files, each wrong in one way, from the run's ground truth."""
    from pipeline.files import rundir
    from pipeline.files.tum import format_tum

    gt = rundir.read_groundtruth(rundir.RunPaths(d / "run"))
    t, p, q = gt.timestamps_ns, gt.p_W, gt.q_WB

    def tum(name: str, t=t, p=p, q=q) -> None:
        (d / f"{name}.tum").write_text(format_tum(t, p, q))

    tum("good")
    tum("unsorted", t=t[[0, 1, 3, 2, *range(4, len(t))]])
    tum("duplicate", t=np.r_[t[:5], t[4], t[6:]])
    tum("gap", t=np.r_[t[:20], t[20:] + 2_000_000_000])
    tum("nan", p=np.where(np.arange(len(t))[:, None] == 7, np.nan, p))
    tum("not_unit", q=q * np.where(np.arange(len(t))[:, None] == 9, 1.5, 1.0))
    tum("five_poses", t=t[:5], p=p[:5], q=q[:5])
    tum("underground", p=p - [0.0, 0.0, 10.0])
    (d / "seven_columns.tum").write_text("0.0 1 2 3 0 0 0\n0.1 1 2 3 0 0 0\n")
    (d / "binary.tum").write_bytes(bytes(range(256)) * 4)
    (d / "euroc_columns").mkdir()
    mocap = d / "euroc_columns" / "mav0" / "mocap0"
    mocap.mkdir(parents=True)
    (mocap / "data.csv").write_text("#timestamp,x,y,z\n0,1,2,3\n10000000,1,2,3\n")


def _cases() -> list[tuple[str, list[str]]]:
    sim = ["-m", "pipeline", "simulate", "--traj", "hover", "--run", "new"]
    imp = ["-m", "pipeline", "import", "--tum"]
    cases: list[tuple[str, list[str]]] = [
        ("simulate: no arguments", ["-m", "pipeline", "simulate"]),
        ("simulate: unknown option", [*sim, "--fast"]),
        (
            "simulate: unknown trajectory",
            ["-m", "pipeline", "simulate", "--traj", "loop", "--run", "new"],
        ),  # fmt: skip
        ("simulate: huge duration", [*sim, "--duration", "1e9"]),
        ("simulate: zero duration", [*sim, "--duration", "0"]),
        ("simulate: negative duration", [*sim, "--duration", "-3"]),
        ("simulate: nan duration", [*sim, "--duration", "nan"]),
        ("simulate: tiny duration", [*sim, "--duration", "1e-9"]),
        ("simulate: negative seed", [*sim, "--seed", "-1"]),
        ("simulate: non-integer seed", [*sim, "--seed", "abc"]),
        ("simulate: missing config", [*sim, "--config", "missing.yaml"]),
        ("simulate: binary config", [*sim, "--config", "binary.yaml"]),
        (
            "simulate: existing run",
            ["-m", "pipeline", "simulate", "--traj", "hover", "--run", "run"],
        ),  # fmt: skip
        (
            "simulate: run under a file",
            ["-m", "pipeline", "simulate", "--traj", "hover", "--run", "a_file/run"],
        ),  # fmt: skip
        ("unknown stage", ["-m", "pipeline", "simulat"]),
    ]
    cases += [(f"simulate: config {n}", [*sim, "--config", f"{n}.yaml"]) for n in BAD_CONFIGS]
    cases += [
        ("render: missing run", ["-m", "pipeline", "render", "--run", "nowhere"]),
        ("render: unknown device", ["-m", "pipeline", "render", "--run", "run", "--device", "tpu"]),
        ("render: not a run", ["-m", "pipeline", "render", "--run", "."]),
        (
            "render: unknown preset",
            ["-m", "pipeline", "render", "--run", "run", "--quality", "ultra"],
        ),  # fmt: skip
        (
            "render: negative threads",
            ["-m", "pipeline", "render", "--run", "run", "--threads", "-1"],
        ),  # fmt: skip
        (
            "render: missing world",
            [
                "-m",
                "pipeline",
                "render",
                "--run",
                "run",
                "--quality",
                "test",
                "--scene",
                "missing.blend",
            ],
        ),  # fmt: skip
        (
            "blender.render: unknown preset",
            ["-m", "blender.render", "--run", "run", "--quality", "ultra"],
        ),  # fmt: skip
        (
            "blender.scene: bad config",
            ["-m", "blender.scene", "--config", "negative_mass.yaml", "--out", "x.blend"],
        ),  # fmt: skip
        ("calibrate: unknown preset", ["-m", "pipeline", "calibrate", "--quality", "ultra"]),
        ("calibrate: not a run", ["-m", "pipeline", "calibrate", "--run", "a_file"]),
        (
            "calibrate: bad config",
            ["-m", "pipeline", "calibrate", "--config", "negative_mass.yaml"],
        ),  # fmt: skip
        ("detect: missing run", ["-m", "pipeline", "detect", "--run", "nowhere"]),
        (
            "detect: missing calibration",
            ["-m", "pipeline", "detect", "--run", "run", "--calibration", "missing.yaml"],
        ),  # fmt: skip
        (
            "detect: corrupt calibration",
            [
                "-m",
                "pipeline",
                "detect",
                "--run",
                "run",
                "--calibration",
                "garbage_calibration.yaml",
            ],
        ),  # fmt: skip
        (
            "detect: misspelt key over the run",
            ["-m", "pipeline", "detect", "--run", "run", "--config", "misspelt_nested.yaml"],
        ),  # fmt: skip
        (
            "evaluate: unknown vision source",
            ["-m", "pipeline", "evaluate", "--run", "run", "--vision", "render"],
        ),  # fmt: skip
        ("evaluate: missing run", ["-m", "pipeline", "evaluate", "--run", "nowhere"]),
        (
            "evaluate: frames of a run without frames",
            ["-m", "pipeline", "evaluate", "--run", "run", "--vision", "frames"],
        ),  # fmt: skip
        (
            "evaluate: YAML error over the run",
            ["-m", "pipeline", "evaluate", "--run", "run", "--config", "yaml_syntax.yaml"],
        ),  # fmt: skip
        (
            "evaluate: corrupt IMU file",
            ["-m", "pipeline", "evaluate", "--run", "bad_imu", "--vision", "none"],
        ),  # fmt: skip
        ("evaluate: binary run config", ["-m", "pipeline", "evaluate", "--run", "bin_config"]),
        (
            "evaluate: invalid YAML run config",
            ["-m", "pipeline", "evaluate", "--run", "yaml_config_run"],
        ),  # fmt: skip
        ("evaluate: binary poses.csv", ["-m", "pipeline", "evaluate", "--run", "bin_poses"]),
        ("evaluate: binary ground truth", ["-m", "pipeline", "evaluate", "--run", "bin_gt"]),
        ("detect: binary frame index", ["-m", "pipeline", "detect", "--run", "bin_cam"]),
        (
            "render: binary ground truth",
            ["-m", "pipeline", "render", "--run", "bin_gt", "--quality", "test"],
        ),  # fmt: skip
        ("train: negative seed", ["-m", "pipeline", "train", "--seed", "-5", "--run", "t"]),
        ("train: zero timesteps", ["-m", "pipeline", "train", "--timesteps", "0", "--run", "t"]),
        (
            "train: bad config",
            ["-m", "pipeline", "train", "--config", "unknown_top.yaml", "--run", "t"],
        ),  # fmt: skip
        (
            "train: missing policy",
            ["-m", "pipeline", "train", "--validate-only", "--policy", "missing.npz", "--run", "t"],
        ),  # fmt: skip
        (
            "train: corrupt policy",
            ["-m", "pipeline", "train", "--validate-only", "--policy", "garbage.npz", "--run", "t"],
        ),  # fmt: skip
        (
            "export-policy: missing policy",
            ["-m", "pipeline", "export-policy", "--from", "missing.npz", "--to", "p.npz"],
        ),  # fmt: skip
        (
            "export-policy: corrupt policy",
            ["-m", "pipeline", "export-policy", "--from", "garbage.npz", "--to", "p.npz"],
        ),  # fmt: skip
        ("paper: unknown preset", ["-m", "pipeline", "paper", "--out", "p", "--quality", "x"]),
        (
            "paper: out is a file",
            ["-m", "pipeline", "paper", "--out", "a_file", "--vision", "none"],
        ),  # fmt: skip
        ("develop: missing run", ["-m", "pipeline", "develop", "--run", "nowhere"]),
        ("import: no source", ["-m", "pipeline", "import", "--run", "new"]),
        ("import: two sources", [*imp, "good.tum", "--euroc", "run", "--run", "new"]),
        ("import: missing file", [*imp, "missing.tum", "--run", "new"]),
        ("import: existing run", [*imp, "good.tum", "--run", "run"]),
        ("import: run under a file", [*imp, "good.tum", "--run", "a_file/run"]),
        ("import: bad offset", [*imp, "good.tum", "--run", "new", "--offset", "1", "2"]),
        (
            "import: infinite offset",
            [*imp, "good.tum", "--run", "new", "--offset", "inf", "0", "0"],
        ),  # fmt: skip
        (
            "import: not a EuRoC sequence",
            ["-m", "pipeline", "import", "--euroc", "yaml_config_run", "--run", "new"],
        ),  # fmt: skip
        (
            "import: EuRoC columns",
            ["-m", "pipeline", "import", "--euroc", "euroc_columns", "--run", "new"],
        ),  # fmt: skip
        ("import: binary EuRoC", ["-m", "pipeline", "import", "--euroc", "bin_gt", "--run", "new"]),
        ("develop: imaging off", ["-m", "pipeline", "develop", "--run", "run"]),
        (
            "develop: no linear frames",
            ["-m", "pipeline", "develop", "--run", "run", "--config", "imaging_on.yaml"],
        ),  # fmt: skip
        (
            "develop: bad config",
            ["-m", "pipeline", "develop", "--run", "run", "--config", "unknown_turbulence.yaml"],
        ),  # fmt: skip
    ]
    cases += [(f"import: {n}", [*imp, f"{n}.tum", "--run", "new"]) for n in (
        "unsorted", "duplicate", "gap", "nan", "not_unit", "five_poses", "underground",
        "seven_columns", "binary")]  # fmt: skip
    return cases


CASES = _cases()


def test_the_corpus_is_large_enough():
    stages = {c[1][2] if c[1][1] == "pipeline" else c[1][1] for c in CASES if len(c[1]) > 2}
    assert len(CASES) >= 60
    assert {"simulate", "render", "calibrate", "detect", "evaluate", "train"} <= stages


#: the cases run as their own process, one per entry point: a ``python -m pipeline`` case and
#: the ``python -m blender.*`` cases
AS_A_PROCESS = {"simulate: config yaml_syntax"} | {
    name for name, argv in CASES if argv[1] != "pipeline"
}


def test_one_case_per_entry_point_runs_as_a_process():
    entries = {argv[1] for _, argv in CASES}
    assert {argv[1] for name, argv in CASES if name in AS_A_PROCESS} == entries
    assert len(AS_A_PROCESS) == len(entries)


def _run(name: str, argv: list[str], where: Path, monkeypatch, capsys) -> tuple[int, str]:
    """Exit code and stderr of ``python ARGV`` in ``where``: a process for
    :data:`AS_A_PROCESS`, else :func:`pipeline.cli.main` in this process."""
    if name in AS_A_PROCESS:
        env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
        proc = subprocess.run(
            [sys.executable, *argv], cwd=where, capture_output=True, text=True, env=env,
            timeout=120,
        )  # fmt: skip
        return proc.returncode, proc.stderr
    monkeypatch.chdir(where)
    code = cli_main(argv[2:])
    return code, capsys.readouterr().err


def _starts_blender(name: str) -> bool:
    """The cases that start a Blender process (a renderer or a ``blender.*`` entry)."""
    return name.startswith(("render:", "blender."))


@pytest.mark.parametrize(
    ("name", "argv"),
    [pytest.param(n, a, marks=[pytest.mark.bpy] if _starts_blender(n) else []) for n, a in CASES],
    ids=[c[0] for c in CASES],
)
def test_misuse_is_one_line_exit_2_and_writes_nothing(name, argv, corpus_dir, monkeypatch, capsys):
    before = _snapshot(corpus_dir)
    code, stderr = _run(name, argv, corpus_dir, monkeypatch, capsys)
    err = [line for line in stderr.splitlines() if line.strip()]
    assert code == 2, (name, code, stderr[-2000:])
    assert "Traceback" not in stderr, stderr
    assert len(err) == 1 and err[0].startswith("error: "), err
    assert _snapshot(corpus_dir) == before, f"{name}: wrote something"
