"""The ``simulate`` stage: fly a trajectory and write the run directory (sensor data, truth).

``python -m pipeline simulate --traj NAME --run DIR [--config FILE] [--seed N] [--duration S]
[--force]``

The flight is :func:`pipeline.flight.fly`; this stage writes it. Everything goes into a temporary
sibling directory first, which replaces ``DIR`` at the end (:func:`pipeline.files.atomic
.atomic_dir`), so an error or a kill leaves no half-written run.
"""

from __future__ import annotations

import argparse
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.config import Config, config_from_layers, config_to_dict
from pipeline.errors import OutputError
from pipeline.files import rundir
from pipeline.files.atomic import atomic_dir, write_text_atomic, write_yaml_atomic
from pipeline.files.policy import flight_policy
from pipeline.files.runconfig import RunBlock, resolve_config, write_run_config
from pipeline.flight import Flight, fly

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SimulationResult:
    run_dir: Path
    n_steps: int
    n_frames: int


def with_duration(cfg: Config, traj_name: str, duration_s: float) -> Config:
    """``cfg`` with trajectory ``traj_name`` lasting ``duration_s`` (validated as config)."""
    cfg.trajectory(traj_name)  # ConfigError naming the choices if unknown
    override = {"trajectories": {traj_name: {"duration_s": duration_s}}}
    return config_from_layers([(config_to_dict(cfg), "config"), (override, "--duration")])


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
        Overrides the trajectory's ``duration_s`` [s] (checked like a config value).
    force : bool
        Replace an existing run directory.

    Raises
    ------
    UserError
        Unknown trajectory, bad duration, existing run without ``force``, unwritable location.
    """
    if duration_s is not None:
        cfg = with_duration(cfg, traj_name, duration_s)
    cfg.trajectory(traj_name)
    run_dir = Path(run_dir)
    if run_dir.exists() and not force:
        raise OutputError(f"{run_dir}: run directory exists (use --force to replace it)")
    with atomic_dir(run_dir) as tmp:  # claimed before any work, so a bad path fails at once
        flight = fly(cfg, traj_name, policy=flight_policy(cfg.controller), progress=progress)
        write_flight(rundir.RunPaths(tmp), cfg, flight)
    log.info("wrote %s: %d steps, %d frame timestamps", run_dir, flight.n_steps,
             len(flight.camera_t_ns))  # fmt: skip
    return SimulationResult(run_dir, flight.n_steps, len(flight.camera_t_ns))


def groundtruth_values(flight: Flight) -> np.ndarray:
    """The columns of ``state_groundtruth_estimate0/data.csv`` after the timestamp."""
    X, sens = flight.X, flight.sensors
    return np.hstack([X[:, 0:3], X[:, 6:10], X[:, 3:6], sens.gyro.bias, sens.accel.bias])


def truth_values(flight: Flight) -> np.ndarray:
    """The columns of ``truth0/data.csv`` after the timestamp."""
    X = flight.X
    return np.hstack([X[:, 10:13], flight.A_W, flight.U, flight.sensors.mag.bias, flight.wind_W,
                      flight.U_cmd])  # fmt: skip


def write_flight(paths: rundir.RunPaths, cfg: Config, flight: Flight) -> None:
    """Write ``flight`` as the EuRoC-style run directory ``paths`` (README "Run directory")."""
    t_ns, sens = flight.t_ns, flight.sensors
    gt = groundtruth_values(flight)
    rundir.write_csv_atomic(paths.groundtruth, rundir.GROUNDTRUTH_HEADER, t_ns, gt)
    extra = truth_values(flight)
    rundir.write_csv_atomic(paths.truth_extra, rundir.TRUTH_HEADER, t_ns, extra)
    imu = np.hstack([sens.gyro.measured, sens.accel.measured])
    rundir.write_csv_atomic(paths.imu, rundir.IMU_HEADER, t_ns, imu)
    rundir.write_csv_atomic(paths.mag, rundir.MAG_HEADER, t_ns, sens.mag.measured)
    gps = np.hstack([sens.gps_p_W, sens.gps_v_W])
    rundir.write_csv_atomic(paths.gps, rundir.GPS_HEADER, t_ns[sens.gps_index], gps)
    rundir.write_cam_index(paths.cam, flight.camera_t_ns)
    if flight.onboard is not None:
        ob = flight.onboard
        rundir.write_csv_atomic(
            paths.onboard, rundir.ONBOARD_HEADER, t_ns, np.hstack([ob.x, ob.std])
        )
        which = "gps_ekf" if ob.counts is None else "ekf with vision"
        write_yaml_atomic(paths.onboard_sensor, {
            "comment": f"onboard {which} (controller.feedback: {cfg.controller.feedback}): "
            "its start",
            "initial_covariance": ob.P0.tolist(),
            "error_state": "dp_W [m], dv_W [m/s], dtheta_B [rad], db_g, db_a, db_m, db_gps_W "
            "[m], ds_a (accelerometer scale factors) [], dk (fx, fy, cx, cy) [px], beta (the "
            "print's curl, sag, lift) [m]",
        })  # fmt: skip
    write_yaml_atomic(paths.imu_sensor, imu_sensor_yaml(cfg))
    block = RunBlock(flight.trajectory, flight.duration_s, cfg.seed, flight.n_steps,
                     len(flight.camera_t_ns))  # fmt: skip
    write_run_config(paths, block, cfg)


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
    add_flight_arguments(p)


def add_flight_arguments(p: argparse.ArgumentParser) -> None:
    """The options of a stage that flies one trajectory (``simulate``, ``fly``)."""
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
    cfg = resolve_config(config_file=args.config, overrides=overrides).cfg
    res = simulate(cfg, args.traj, args.run, args.duration, force=args.force)
    write_text_atomic(res.run_dir.parent / "LATEST", res.run_dir.name + "\n")
    print(f"{res.run_dir}: {res.n_steps} steps, {res.n_frames} frame timestamps")
    return 0
