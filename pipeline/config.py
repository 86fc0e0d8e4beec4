"""The project's configuration: typed, validated sections loaded from ``configs/*.yaml``.

``configs/default.yaml`` is the single source of every default value; the dataclasses below
carry types, units and ranges but no defaults. Layers overlay it key by key (mappings merge,
other values replace) in one order for every stage (:func:`config_from_layers`):
default.yaml < the run's stored ``config.yaml`` < ``--config FILE`` < command-line options.
Checks that span keys or sections live in the ``validate`` methods, so nothing a user can put in
a config reaches the code unchecked.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pipeline.config_render import (  # noqa: F401 - the sections are part of this API
    CURB_SIZE_M,
    AirframeConfig,
    BoardConfig,
    CameraConfig,
    ImagingConfig,
    RenderConfig,
    RenderPreset,
    WorldConfig,
)
from pipeline.config_sections import (  # noqa: F401 - the sections are part of this API
    NONNEG,
    POS,
    CalibrationConfig,
    ControllerConfig,
    ConventionalConfig,
    DisturbancesConfig,
    EkfConfig,
    EstimatorsConfig,
    EvaluationConfig,
    GpsConfig,
    GyroNoiseConfig,
    LqrConfig,
    MotorConfig,
    NoiseConfig,
    PpoConfig,
    SensorsConfig,
    SimConfig,
    SyntheticVisionConfig,
    TrajectoryConfig,
    VehicleConfig,
    VibrationConfig,
    VisionConfig,
    WindConfig,
)
from pipeline.configio import build, deep_merge, load_yaml, to_plain, type_hints
from pipeline.errors import ConfigError

REPO_ROOT = Path(__file__).resolve().parent.parent
CONFIG_DIR = REPO_ROOT / "configs"
DEFAULT_CONFIG = CONFIG_DIR / "default.yaml"
#: the paper's idealised conditions; also what a run stored before the realistic flight existed
#: (its config has no ``disturbances`` section) was flown and scored under
PAPER_CONFIG = CONFIG_DIR / "paper.yaml"


@dataclass(frozen=True)
class Config:
    """The whole resolved configuration of a run."""

    seed: int = field(metadata=NONNEG)
    sim: SimConfig
    vehicle: VehicleConfig
    disturbances: DisturbancesConfig
    sensors: SensorsConfig
    controller: ControllerConfig
    camera: CameraConfig
    imaging: ImagingConfig
    airframe: AirframeConfig
    board: BoardConfig
    world: WorldConfig
    render: RenderConfig
    trajectories: dict[str, TrajectoryConfig]
    estimators: EstimatorsConfig
    vision: VisionConfig
    ppo: PpoConfig

    def validate(self) -> None:
        """Checks that span sections (each message names the dotted keys involved)."""
        sim = self.sim
        for name, t in self.trajectories.items():
            key = f"trajectories.{name}.duration_s"
            steps = t.duration_s * sim.rate_hz
            if steps > sim.max_steps:
                raise ValueError(
                    f"{key}: {t.duration_s:g} s at sim.rate_hz {sim.rate_hz:g} is {steps:.3g} "
                    f"steps, more than sim.max_steps ({sim.max_steps})"
                )
            if t.duration_s < sim.dt_s:
                raise ValueError(
                    f"{key}: {t.duration_s:g} s is shorter than one system step "
                    f"({sim.dt_s:g} s at sim.rate_hz {sim.rate_hz:g})"
                )
        gps_every = sim.rate_hz / self.sensors.gps.rate_hz
        if gps_every < 1.0 - 1e-9 or abs(gps_every - round(gps_every)) > 1e-9:
            raise ValueError(
                f"sensors.gps.rate_hz ({self.sensors.gps.rate_hz:g}) must divide sim.rate_hz "
                f"({sim.rate_hz:g}) into a whole number of steps"
            )
        cam = self.camera
        if cam.clip_end_m <= cam.clip_start_m:
            raise ValueError("camera.clip_end_m must exceed camera.clip_start_m")
        for name, pr in self.render.presets.items():
            if (pr.segmentation or pr.normals or pr.flow) and any(cam.distortion_k1_k2_p1_p2_k3):
                raise ValueError(
                    f"render.presets.{name}: the ground-truth passes are in the pinhole geometry "
                    "the renderer draws; with camera.distortion_k1_k2_p1_p2_k3 set they would not "
                    "match the distorted frames (switch the passes or the distortion off)"
                )
            if (pr.segmentation or pr.flow) and not pr.depth:
                raise ValueError(
                    f"render.presets.{name}: segmentation and flow need depth: true (the margin "
                    "and the motion field are found from each pixel's depth)"
                )
            if pr.height_px * cam.sensor_width_mm > pr.width_px * cam.sensor_height_mm * (
                1 + 1e-12
            ):
                raise ValueError(
                    f"render.presets.{name}: {pr.width_px}x{pr.height_px} px is taller than the "
                    f"sensor ({cam.sensor_width_mm:g}x{cam.sensor_height_mm:g} mm, fitted "
                    "horizontally)"
                )
        if self.world.ground_offset_m <= self.board.stack_m:
            what = "board.thickness_m" if self.board.backing == "none" else (
                "board.thickness_m + board.backing_thickness_m")  # fmt: skip
            raise ValueError(
                f"world.ground_offset_m ({self.world.ground_offset_m:g} m) must exceed {what} "
                f"({self.board.stack_m:g} m): the ground lies under the sheet"
            )
        world, board = self.world, self.board
        if board.backing != "none" and board.backing_thickness_m < 1e-4:
            raise ValueError(
                f"board.backing_thickness_m ({board.backing_thickness_m:g} m) must be at least "
                "0.1 mm for a backing (or board.backing: none)"
            )
        half_y = board.footprint_half_sides_m[1]  # the sheet's, or its backing's
        if 0.0 < world.curb_distance_m < half_y + CURB_SIZE_M[1]:
            raise ValueError(
                f"world.curb_distance_m ({world.curb_distance_m:g} m) must be 0 (no kerb) or at "
                f"least the board's half side plus the kerb's height ({half_y + CURB_SIZE_M[1]:g}"
                " m): the kerb and its shadow stay off the print and its backing"
            )
        if world.lighting == "indoor" and world.cloud_cover > 0.0:
            raise ValueError("world.cloud_cover must be 0 under world.lighting: indoor")
        if world.lighting == "indoor" and world.indoor_ceiling_m <= self.sim.altitude_m:
            raise ValueError(
                f"world.indoor_ceiling_m ({world.indoor_ceiling_m:g} m) must be above "
                f"sim.altitude_m ({self.sim.altitude_m:g} m): the vehicle flies under it"
            )
        if 0.0 < world.ground_marking_offset_m < half_y:
            raise ValueError(
                f"world.ground_marking_offset_m ({world.ground_marking_offset_m:g} m) must be 0 "
                f"(no line) or at least the board's half side ({half_y:g} m): the line is "
                "painted on the ground, not on the print or its backing"
            )
        if any(cam.distortion_k1_k2_p1_p2_k3) and not self.imaging.enabled:
            raise ValueError(
                "camera.distortion_k1_k2_p1_p2_k3 needs imaging.enabled: the distortion is "
                "applied to the linear frames with the sensor model"
            )
        if self.ppo.trajectory not in self.trajectories:
            raise ValueError(
                f"ppo.trajectory: {self.ppo.trajectory!r} is not a trajectory "
                f"({', '.join(sorted(self.trajectories))})"
            )
        if self.ppo.batch_size > self.ppo.n_envs * self.ppo.n_steps:
            raise ValueError("ppo.batch_size must not exceed ppo.n_envs * ppo.n_steps")

    def conditions(self) -> dict[str, Any]:
        """The flight and estimator conditions a result depends on (named in every report)."""
        d = self.disturbances
        turb = {"none": "no turbulence", "mean_wind": "Dryden turbulence of that wind"}.get(
            d.wind.turbulence, f"{d.wind.turbulence} Dryden turbulence"
        )  # fmt: skip
        calm = d.wind.turbulence == "none" and not any(d.wind.mean_W_m_s)
        v = d.vibration
        s, g = self.sensors, self.sensors.gps
        terms = [s.accel.scale_factor_std, s.accel.cross_axis_std, s.gyro.scale_factor_std,
                 s.gyro.cross_axis_std, s.gyro.g_sensitivity_std, s.mag.scale_factor_std,
                 s.mag.cross_axis_std]  # fmt: skip
        gps = (
            f"white {g.position_std_m:g} m"
            if g.correlation_time_s == 0.0
            else f"Gauss-Markov {g.position_std_m:g} m, τ {g.correlation_time_s:g} s"
        ) + (f" + {g.white_position_std_m:g} m white" if g.white_position_std_m else "")
        ekf = self.estimators.ekf
        return {
            "wind": "still air" if calm else f"mean wind {list(d.wind.mean_W_m_s)} m/s, {turb}",
            "motors": f"lag {1e3 * d.motors.time_constant_s:g} ms, thrust noise "
            f"{100 * d.motors.thrust_noise_frac:g} %",
            "vibration": "none" if v.accel_amplitude_m_s2 == v.gyro_amplitude_rad_s == 0 else (
                f"{v.accel_amplitude_m_s2:g} m/s², {v.gyro_amplitude_rad_s:g} rad/s"
            ),  # fmt: skip
            "feedback": self.controller.feedback,
            "start": self.estimators.ekf.initialisation,
            "accel_sample": self.estimators.conventional.accel_sample,
            "turn_on_bias_std": {"accel_m_s2": self.sensors.accel.turn_on_bias_std,
                                 "gyro_rad_s": self.sensors.gyro.turn_on_bias_std},
            "sensor_errors": "datasheet (scale, cross-axis, g-sensitivity, soft iron)"
            if any(terms) else "none",
            "gps": gps,
            "ekf_tuning": f"{ekf.tuning} x{ekf.noise_scale:g}",
            "converged_position_m": self.estimators.ekf.converged_position_m,
            "seed": self.seed,
        }  # fmt: skip

    def trajectory(self, name: str) -> TrajectoryConfig:
        """The named trajectory (ConfigError naming the choices if unknown)."""
        try:
            return self.trajectories[name]
        except KeyError:
            raise ConfigError(
                f"unknown trajectory {name!r} (choose from: {', '.join(sorted(self.trajectories))})"
            ) from None

    def preset(self, name: str | None = None) -> RenderPreset:
        """The named render preset, or the default one (ConfigError if unknown)."""
        key = self.render.preset if name is None else name
        try:
            return self.render.presets[key]
        except KeyError:
            raise ConfigError(
                f"unknown render preset {key!r} "
                f"(choose from: {', '.join(sorted(self.render.presets))})"
            ) from None


Layer = tuple[Mapping[str, Any], str]  # (data, where it came from: a file name or "command line")


def config_from_layers(layers: Sequence[Layer]) -> Config:
    """``configs/default.yaml`` overlaid by ``layers`` in order: THE precedence rule.

    Every stage resolves its config through this function (most through
    :func:`pipeline.files.runconfig.resolve_config`): default.yaml < the run's stored
    ``config.yaml`` (stages that read a run) < ``--config FILE`` < command-line options. Each
    layer's keys are checked against the schema on their own, so an unknown key names its file;
    a bad value names the layers that were merged.

    Raises
    ------
    ConfigError
        On a missing/invalid file, an unknown key, a wrong type, an out-of-range value or an
        inconsistent combination (:meth:`Config.validate`); the message names the source and the
        dotted key.
    """
    data = load_yaml(DEFAULT_CONFIG)
    names = []
    for layer, where in layers:
        _check_keys(dict(layer), Config, where)
        data = deep_merge(data, layer)
        names.append(where)
    return build(Config, data, " + ".join(names) or str(DEFAULT_CONFIG.relative_to(REPO_ROOT)))


def load_config(path: Path | str | None = None, overrides: dict[str, Any] | None = None) -> Config:
    """default.yaml < the file ``path`` < ``overrides`` (see :func:`config_from_layers`)."""
    layers: list[Layer] = []
    if path is not None:
        layers.append((load_yaml(Path(path)), str(path)))
    if overrides:
        layers.append((overrides, "command line"))
    return config_from_layers(layers)


def _check_keys(data: Mapping[str, Any], cls: type, where: str, prefix: str = "") -> None:
    """Raise ConfigError for the first key of ``data`` that ``cls`` does not define."""
    import typing

    hints = type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    for key, value in data.items():
        dotted = f"{prefix}{key}"
        if key not in names:
            raise ConfigError(f"{where}: {dotted}: unknown key (known: {', '.join(sorted(names))})")
        tp = hints[key]
        if dataclasses.is_dataclass(tp) and isinstance(value, dict):
            _check_keys(value, tp, where, dotted + ".")  # type: ignore[arg-type]
        elif typing.get_origin(tp) is dict and isinstance(value, dict):
            vtype = typing.get_args(tp)[1]
            for name, sub in value.items():
                if dataclasses.is_dataclass(vtype) and isinstance(sub, dict):
                    _check_keys(sub, vtype, where, f"{dotted}.{name}.")  # type: ignore[arg-type]


def config_to_dict(cfg: Config) -> dict[str, Any]:
    """Plain-data form of ``cfg`` for writing ``config.yaml`` next to outputs."""
    return to_plain(cfg)  # type: ignore[no-any-return]


def stored_config_layers(data: Mapping[str, Any], where: str) -> list[Layer]:
    """The layers of a run's stored config over default.yaml.

    The stored values overlay today's defaults, so a run written before a config key existed
    still loads with the new key's default; a stored key that no longer exists is an error, but a
    renamed one (:data:`RENAMED_KEYS`) is read under its new name. A run stored before the
    realistic flight (no ``disturbances`` section) gets the paper profile underneath, so the keys
    it predates take the values it was flown and scored with. A stored render preset that
    predates a preset key takes that key's code default (``supersample``: 1), what it was
    rendered with, not today's configs/default.yaml value.
    """
    layers: list[Layer] = []
    if "disturbances" not in data:
        layers.append((load_yaml(PAPER_CONFIG), f"{PAPER_CONFIG.name} (run predates its keys)"))
    return [*layers, (_with_preset_defaults(_renamed(data)), where)]


def _with_preset_defaults(data: Mapping[str, Any]) -> Mapping[str, Any]:
    """``data`` with each stored render preset's missing keys at their code defaults."""
    presets = (data.get("render") or {}).get("presets") if isinstance(data, Mapping) else None
    if not isinstance(presets, Mapping):
        return data
    defaults = {f.name: f.default for f in dataclasses.fields(RenderPreset)
                if f.default is not dataclasses.MISSING}  # fmt: skip
    filled = {name: {**defaults, **p} if isinstance(p, Mapping) else p
              for name, p in presets.items()}  # fmt: skip
    return {**data, "render": {**data["render"], "presets": filled}}


#: stored config keys that were renamed: (section, old name, new name)
RENAMED_KEYS = (("render", "quality", "preset"),)  # the default preset's name


def with_renamed_keys(mapping: Mapping[str, Any], renames: Mapping[str, str]) -> dict[str, Any]:
    """``mapping`` with each old key of ``renames`` (old -> new) under its new name; where both
    names are present the new one wins (a file written before a rename still reads)."""
    out = dict(mapping)
    for old, new in renames.items():
        if old in out:
            out.setdefault(new, out.pop(old))
    return out


def _renamed(data: Mapping[str, Any]) -> Mapping[str, Any]:
    """``data`` with the keys of :data:`RENAMED_KEYS` under their new names."""
    out = dict(data)
    for section, old, new in RENAMED_KEYS:
        block = out.get(section)
        if isinstance(block, Mapping) and old in block:
            out[section] = with_renamed_keys(block, {old: new})
    return out


def config_from_dict(data: dict[str, Any], where: str) -> Config:
    """Rebuild a :class:`Config` from its plain form (e.g. a run's stored ``config.yaml``)."""
    return config_from_layers(stored_config_layers(data, where))
