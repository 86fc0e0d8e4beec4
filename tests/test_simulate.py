"""The simulate stage: run-directory layout, determinism, and bad input."""

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from pipeline.cli import main as cli_main
from pipeline.config import load_config
from pipeline.files.rundir import RunPaths, read_cam_index, read_csv, read_groundtruth
from pipeline.stages.simulate import simulate

ROOT = Path(__file__).resolve().parent.parent


def tree(d: Path) -> dict[str, bytes]:
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


def test_run_directory_layout(cfg, tmp_path):
    d = tmp_path / "run"
    res = simulate(cfg, "random", d, 2.0, progress=False)
    paths = RunPaths(d)
    for f in (paths.config, paths.groundtruth, paths.truth_extra, paths.imu, paths.imu_sensor,
              paths.mag, paths.gps, paths.cam):  # fmt: skip
        assert f.is_file(), f
    gt = read_groundtruth(paths)
    assert res.n_steps == 201 and len(gt.timestamps_ns) == 201
    assert np.array_equal(gt.timestamps_ns, np.arange(201) * 10_000_000)
    t_cam, names = read_cam_index(paths.cam)
    assert np.array_equal(t_cam, gt.timestamps_ns[::10]) and names[1] == "100000000.png"
    assert np.allclose(np.linalg.norm(gt.q_WB, axis=1), 1.0)
    t_gps, _ = read_csv(paths.gps, 6)
    assert np.array_equal(t_gps, gt.timestamps_ns[::10])
    header = paths.imu.read_text().splitlines()[0]
    assert header.startswith("#timestamp [ns],w_RS_S_x [rad s^-1]")
    assert not list(tmp_path.glob(".tmp-*"))


def test_same_seed_same_bytes_other_seed_other_data(cfg, tmp_path):
    simulate(cfg, "random", tmp_path / "a", 1.0, progress=False)
    simulate(cfg, "random", tmp_path / "b", 1.0, progress=False)
    assert tree(tmp_path / "a") == tree(tmp_path / "b")
    other = load_config(overrides={"seed": cfg.seed + 1})
    simulate(other, "random", tmp_path / "c", 1.0, progress=False)
    a, c = tree(tmp_path / "a"), tree(tmp_path / "c")
    for name in ("mav0/imu0/data.csv", "mav0/mag0/data.csv", "mav0/gps0/data.csv"):
        assert a[name] != c[name], name


def test_hover_starts_and_stays_at_setpoint(paper_cfg, tmp_path):
    simulate(paper_cfg, "hover", tmp_path / "h", 5.0, progress=False)
    gt = read_groundtruth(RunPaths(tmp_path / "h"))
    err = np.linalg.norm(gt.p_W - [0, 0, paper_cfg.sim.altitude_m], axis=1)
    assert err.max() < 0.01


@dataclass(frozen=True)
class Exit:
    returncode: int
    stderr: str


@pytest.fixture
def cli(capsys, monkeypatch):
    """``python -m pipeline ARGS`` from the repository root, run in this process
    (:func:`pipeline.cli.main`; tests/test_misuse.py runs the command as a process)."""
    monkeypatch.chdir(ROOT)

    def run(*args: str) -> Exit:
        code = cli_main(list(args))
        return Exit(code, capsys.readouterr().err)

    return run


@pytest.mark.parametrize(
    ("yaml_text", "message"),
    [
        ("vehicle:\n  mass_kgs: 1.0\n", "vehicle.mass_kgs: unknown key"),
        ("vehicle:\n  mass_kg: heavy\n", "vehicle.mass_kg: must be a number"),
        ("vehicle:\n  mass_kg: -1.0\n", "vehicle.mass_kg: must be > 0"),
        ("sensors:\n  bias_model: linear\n", "sensors.bias_model: must be one of"),
        ("seed: [1\n", "invalid YAML"),
        ("- 1\n- 2\n", "top level must be a mapping"),
    ],
)
def test_bad_config_is_one_line_exit_2_nothing_written(tmp_path, yaml_text, message, cli):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml_text)
    r = cli("simulate", "--traj", "hover", "--run", str(tmp_path / "run"), "--config", str(bad))
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and str(bad) in lines[0], r.stderr
    assert not (tmp_path / "run").exists()


def test_unknown_trajectory_and_missing_config(tmp_path, cli):
    r = cli("simulate", "--traj", "loop", "--run", str(tmp_path / "run"))
    assert r.returncode == 2 and "unknown trajectory 'loop'" in r.stderr
    assert "hover" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    r = cli("simulate", "--traj", "hover", "--run", str(tmp_path / "run"), "--config", "nope.yaml")
    assert r.returncode == 2 and "nope.yaml: config file not found" in r.stderr
    assert not (tmp_path / "run").exists()


def test_unwritable_output_and_existing_run(tmp_path, cli):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    r = cli("simulate", "--traj", "hover", "--run", str(blocker / "run"), "--duration", "0.1")
    assert r.returncode == 2 and "cannot" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert blocker.read_text() == "not a directory"
    ok = cli("simulate", "--traj", "hover", "--run", str(tmp_path / "r"), "--duration", "0.1")
    assert ok.returncode == 0, ok.stderr
    before = tree(tmp_path / "r")
    again = cli("simulate", "--traj", "hover", "--run", str(tmp_path / "r"), "--duration", "0.2")
    assert again.returncode == 2 and "exists" in again.stderr
    assert tree(tmp_path / "r") == before
    forced = cli(
        "simulate", "--traj", "hover", "--run", str(tmp_path / "r"), "--duration", "0.2", "--force"
    )
    assert forced.returncode == 0 and len(read_groundtruth(RunPaths(tmp_path / "r")).t_s) == 21
