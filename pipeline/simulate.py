"""The ``simulate`` stage: fly a trajectory and write the run directory (sensor data, truth).

The controller flies on ground truth; the estimators are run and scored offline by
``evaluate``. Everything is written into a temporary sibling directory first and renamed into
place at the end, so an error or a kill leaves no half-written run.
"""

from __future__ import annotations

import argparse
import logging
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from pipeline import rundir
from pipeline.config import Config, TrajectoryConfig, config_to_dict, load_config
from pipeline.controllers import make_controller
from pipeline.dynamics import State, make_vehicle, specific_force_B, step
from pipeline.errors import OutputError, UserError
from pipeline.geometry import quat_to_rotmat
from pipeline.provenance import provenance
from pipeline.sensors import SensorStreams, simulate_sensors
from pipeline.trajectories import make_flight

log = logging.getLogger(__name__)

#: Order of the independent random streams spawned from the run seed (never reorder).
STREAMS = ("initial_state", "accel", "gyro", "mag", "gps", "render")


@dataclass(frozen=True)
class SimulationResult:
    run_dir: Path
    n_steps: int
    n_frames: int


def spawn_streams(seed: int) -> dict[str, np.random.SeedSequence]:
    """One independent ``SeedSequence`` per consumer, spawned from the run seed."""
    return dict(zip(STREAMS, np.random.SeedSequence(seed).spawn(len(STREAMS))))


def cycles_seed(seed: int) -> int:
    """Cycles' integer seed, derived from the run seed's ``render`` stream."""
    return int(spawn_streams(seed)["render"].generate_state(1)[0] % (2**31 - 1))


def simulate(
    cfg: Config, traj_name: str, run_dir: Path, duration_s: float | None = None,
    *, force: bool = False, progress: bool = True,
) -> SimulationResult:  # fmt: skip
    """Fly trajectory ``traj_name`` and write the run directory ``run_dir``.

    Parameters
    ----------
    cfg : Config
        Resolved configuration (its ``seed`` drives every random stream).
    duration_s : float, optional
        Overrides the trajectory's duration [s].
    force : bool
        Replace an existing run directory.

    Raises
    ------
    UserError
        Unknown trajectory, existing run without ``force``, unwritable location.
    """
    traj = cfg.trajectory(traj_name)
    duration = traj.duration_s if duration_s is None else duration_s
    if duration <= 0:
        raise UserError(f"--duration must be > 0, got {duration}")
    run_dir = Path(run_dir)
    if run_dir.exists() and not force:
        raise OutputError(f"{run_dir}: run directory exists (use --force to replace it)")
    # Claim the output location before any work, so a bad path fails at once.
    parent = run_dir.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".tmp-{run_dir.name}-", dir=parent))
    except OSError as e:
        raise OutputError(f"{parent}: cannot create run directory: {e.strerror}") from None
    try:
        return _simulate_into(cfg, traj_name, traj, duration, run_dir, tmp, progress)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)


def _simulate_into(
    cfg: Config, traj_name: str, traj: TrajectoryConfig, duration: float, run_dir: Path,
    tmp: Path, progress: bool,
) -> SimulationResult:  # fmt: skip
    """Fly, write everything into ``tmp``, then rename ``tmp`` onto ``run_dir``."""
    dt = cfg.sim.dt_s
    n = int(round(duration / dt)) + 1
    streams = spawn_streams(cfg.seed)
    rng = {k: np.random.default_rng(s) for k, s in streams.items()}
    vehicle = make_vehicle(cfg.vehicle)
    controller = make_controller(cfg.controller, vehicle, dt)
    flight = make_flight(traj, cfg.sim.altitude_m, n, dt, rng["initial_state"])

    X = np.empty((n, 13))
    U = np.empty((n, 4))
    F_B = np.empty((n, 3))
    A_W = np.empty((n, 3))
    state: State = flight.initial
    g = np.array([0.0, 0.0, cfg.vehicle.gravity_m_s2])
    for k in tqdm(range(n), desc=f"simulate {traj_name}", unit="step", disable=not progress):
        u = np.clip(
            controller(state, flight.p_ref_W[k]),
            cfg.vehicle.motor_force_min_N, cfg.vehicle.motor_force_max_N,
        )  # fmt: skip
        X[k], U[k] = state.to_vector(), u
        F_B[k] = specific_force_B(vehicle, state, u)
        A_W[k] = quat_to_rotmat(state.q_WB) @ F_B[k] - g
        if k + 1 < n:
            state = step(vehicle, state, u, dt, cfg.sim.dynamics_substeps)

    R_WB = quat_to_rotmat(X[:, 6:10])
    sens = simulate_sensors(
        cfg.sensors, dt, F_B, X[:, 10:13], R_WB, X[:, 0:3], X[:, 3:6],
        SensorStreams(rng["accel"], rng["gyro"], rng["mag"], rng["gps"]),
    )  # fmt: skip
    t_ns = np.arange(n, dtype=np.int64) * cfg.sim.dt_ns
    cam_t = t_ns[:: cfg.sim.camera_every_n_steps]

    try:
        paths = rundir.RunPaths(tmp)
        gt = np.hstack([X[:, 0:3], X[:, 6:10], X[:, 3:6], sens.gyro.bias, sens.accel.bias])
        rundir.write_csv_atomic(paths.groundtruth, rundir.GROUNDTRUTH_HEADER, t_ns, gt)
        extra = np.hstack([X[:, 10:13], A_W, U, sens.mag.bias])
        rundir.write_csv_atomic(paths.truth_extra, rundir.TRUTH_HEADER, t_ns, extra)
        imu = np.hstack([sens.gyro.measured, sens.accel.measured])
        rundir.write_csv_atomic(paths.imu, rundir.IMU_HEADER, t_ns, imu)
        rundir.write_csv_atomic(paths.mag, rundir.MAG_HEADER, t_ns, sens.mag.measured)
        gps = np.hstack([sens.gps_p_W, sens.gps_v_W])
        rundir.write_csv_atomic(paths.gps, rundir.GPS_HEADER, t_ns[sens.gps_index], gps)
        rundir.write_cam_index(paths.cam, cam_t)
        rundir.write_yaml_atomic(paths.imu_sensor, imu_sensor_yaml(cfg))
        rundir.write_yaml_atomic(
            paths.config,
            {
                "run": {
                    "trajectory": traj_name,
                    "duration_s": duration,
                    "seed": cfg.seed,
                    "streams": list(STREAMS),
                    "cycles_seed": cycles_seed(cfg.seed),
                    "n_steps": n,
                    "n_frames": len(cam_t),
                },
                "provenance": provenance(),
                "config": config_to_dict(cfg),
            },
        )
        if run_dir.exists():
            old = Path(tempfile.mkdtemp(prefix=f".old-{run_dir.name}-", dir=run_dir.parent))
            run_dir.rename(old / run_dir.name)
            tmp.rename(run_dir)
            shutil.rmtree(old)
        else:
            tmp.rename(run_dir)
    except OSError as e:
        raise OutputError(f"{run_dir}: cannot write run directory: {e.strerror}") from None
    log.info("wrote %s: %d steps, %d frame timestamps", run_dir, n, len(cam_t))
    return SimulationResult(run_dir, n, len(cam_t))


def imu_sensor_yaml(cfg: Config) -> dict[str, object]:
    """Kalibr/EuRoC-style ``imu0/sensor.yaml``: noise densities and random walks."""
    rate = cfg.sim.rate_hz
    s = cfg.sensors
    rw_note = "random walk [unit s^-0.5]" if s.bias_model == "random_walk" else "per-step ramp"
    return {
        "sensor_type": "imu",
        "comment": f"simulated MEMS IMU; bias model {s.bias_model} ({rw_note})",
        "T_BS": {"cols": 4, "rows": 4, "data": np.eye(4).ravel().tolist()},
        "rate_hz": rate,
        "gyroscope_noise_density": float(s.gyro.noise_std / np.sqrt(rate)),
        "gyroscope_random_walk": s.gyro.bias_drift,
        "accelerometer_noise_density": float(s.accel.noise_std / np.sqrt(rate)),
        "accelerometer_random_walk": s.accel.bias_drift,
    }


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--traj", required=True, help="trajectory name from the config (hover, random, survey)"
    )
    p.add_argument("--run", required=True, type=Path, help="run directory to write")
    p.add_argument("--config", type=Path, help="YAML file overlaying configs/default.yaml")
    p.add_argument("--seed", type=int, help="run seed (overrides the config's)")
    p.add_argument(
        "--duration", type=float, help="flight duration [s] (overrides the trajectory's)"
    )
    p.add_argument("--force", action="store_true", help="replace an existing run directory")


def run_cli(args: argparse.Namespace) -> int:
    overrides = {"seed": args.seed} if args.seed is not None else None
    cfg = load_config(args.config, overrides)
    res = simulate(cfg, args.traj, args.run, args.duration, force=args.force)
    rundir.write_text_atomic(res.run_dir.parent / "LATEST", res.run_dir.name + "\n")
    print(f"{res.run_dir}: {res.n_steps} steps, {res.n_frames} frame timestamps")
    return 0
