"""The scene's and the camera's sections of the configuration: the camera, its image sensor,
the airframe the renderer draws, the board, the world and the render presets.

Like :mod:`pipeline.config_sections` (the flight's, the estimators' and vision's sections) they
carry no defaults and keep their ranges in each field's metadata; the world resolves the sun's
place from a clock (:mod:`pipeline.sun`, part of the base layer for that).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from pipeline.config_sections import NONNEG, POS
from pipeline.errors import ConfigError
from pipeline.sun import parse_local_time, solar_position


@dataclass(frozen=True)
class CameraConfig:
    """Downward pinhole camera fixed to the body (paper §4)."""

    sensor_width_mm: float = field(metadata=POS)
    sensor_height_mm: float = field(metadata=POS)
    focal_length_mm: float = field(metadata=POS)
    R_B_C_euler321_deg: tuple[float, float, float]  # roll, pitch, yaw of C in B (3-2-1)
    p_B_C_m: tuple[float, float, float]  # camera centre in the body frame
    clip_start_m: float = field(metadata=POS)
    clip_end_m: float = field(metadata=POS)
    # the camera as mounted: the nominal T_B_C composed with this rotation and offset (in C);
    # frames are rendered from it, estimators use the nominal one
    mount_error_euler321_deg: tuple[float, float, float]
    mount_error_m: tuple[float, float, float]
    # camera-IMU offset: the frame stamped t was exposed (centred) at t + δ on the IMU clock
    time_offset_ms: float
    readout_ms: float = field(metadata=NONNEG)  # rolling shutter: top to bottom row; 0: global
    # radial-tangential lens distortion (OpenCV k1 k2 p1 p2 k3) applied to the images
    distortion_k1_k2_p1_p2_k3: tuple[float, float, float, float, float]
    # more cameras of the same lens and sensor on the body, rendered beside cam0 (mav0/cam1,
    # ...; pipeline.camera.rig_T_B_C): a stereo partner this far along cam0's +x_C (its right;
    # 0: none), and a forward-looking camera at forward_p_B_C_m, its optical axis along the
    # body's +x pitched down by forward_tilt_deg (cam0's intrinsics, shutter and clock)
    stereo_baseline_m: float = field(metadata=NONNEG)
    forward_camera: bool
    forward_tilt_deg: float = field(metadata={"min": -90.0, "max": 90.0})
    forward_p_B_C_m: tuple[float, float, float]


@dataclass(frozen=True)
class ImagingConfig:
    """The image sensor applied to the linear render (pipeline/imaging.py; EMVA 1288)."""

    enabled: bool  # false: Blender's own encoding of the render (no sensor noise)
    full_well_e: float = field(metadata=POS)  # full-well capacity W [e-]
    read_noise_e: float = field(metadata=NONNEG)  # σ_r [e-]
    dark_offset_dn: float = field(metadata=NONNEG)  # black level D [DN]
    adc_bits: int = field(metadata={"min": 8, "max": 16})
    iso: float = field(metadata=POS)  # manual: the gain (iso / base_iso)
    base_iso: float = field(metadata=POS)  # the ISO at which W fills the ADC (gain 1)
    shot_noise: bool
    # auto: the gain from the metered frame (base_iso to max_iso), manual: iso; both collect
    # electrons_per_radiance_s x the exposure time; fixed: reference_radiance reaches
    # target_fraction whatever the exposure (an idealised camera)
    exposure: Literal["auto", "manual", "fixed"]
    reference_radiance: float = field(metadata=POS)  # the radiance the target level shows as
    auto_percentile: float = field(metadata={"gt": 0.0, "max": 100.0})  # auto: metered value
    target_fraction: float = field(metadata={"gt": 0.0, "max": 1.0})  # of full scale
    output_bits: Literal[8, 16]
    jpeg_quality: int = field(metadata={"min": 0, "max": 100})  # 0: lossless PNG
    # the photon count: signal electrons a second of exposure per unit of linear radiance
    # (optics, aperture, quantum efficiency and pixel area in one number)
    electrons_per_radiance_s: float = field(metadata=POS)
    max_iso: float = field(metadata=POS)  # auto: the highest gain it may use
    # the exposure time of a frame rendered without motion blur (the preset's shutter_s 0) [s]
    unblurred_exposure_s: float = field(metadata=POS)
    # preset: the render preset's shutter_s (shutter priority); auto: the time that brings the
    # print's white, metered from the world's light, to target_fraction at the base gain, up to
    # max_exposure_s (then the gain: a camera's program exposure); the blur is rendered with it
    exposure_time: Literal["preset", "auto"]
    max_exposure_s: float = field(metadata=POS)
    # rgb: three values a pixel (an idealised sensor); rggb: a Bayer colour filter array
    # (R at row 0, column 0), demosaiced; mono: no filter (all the light, one value a pixel)
    color_filter: Literal["rgb", "rggb", "mono"]
    demosaic: Literal["bilinear", "edge_aware"]
    # white_patch: the brightest pixels' colour (above this percentile of luminance) is white;
    # none: the channels as the sensor gives them (a sky-lit scene stays blue)
    white_balance: Literal["none", "white_patch"]
    white_balance_percentile: float = field(metadata={"min": 50.0, "max": 100.0})
    vignetting_cos4: bool  # the lens's natural fall-off, cos^4 of the ray's angle
    # mechanical vignetting (the housing's window, a hood): a smooth fall-off from this fraction
    # of the half-diagonal to the corner, where it takes away vignetting_mechanical_depth
    vignetting_mechanical_start: float = field(metadata={"min": 0.0, "max": 1.0})
    vignetting_mechanical_depth: float = field(metadata={"min": 0.0, "max": 1.0})
    # the optical low-pass filter in front of the sensor: a birefringent plate pair that splits
    # each point into four, this many pixels apart along x and y (0: none; 1: the usual one,
    # which takes out the pixel grid's Nyquist frequency); the radiance is spread before the
    # colour filter array samples it (no aliased false colour from pixel-sized detail)
    olpf_px: float = field(metadata={"min": 0.0, "max": 2.0})
    prnu_pct: float = field(metadata=NONNEG)  # gain non-uniformity, 1 σ [%]
    dsnu_e: float = field(metadata=NONNEG)  # dark-signal non-uniformity, 1 σ [e-]
    dark_current_e_s: float = field(metadata=NONNEG)  # mean dark current [e-/s]
    hot_pixel_fraction: float = field(metadata={"min": 0.0, "max": 0.01})
    hot_pixel_e_s: float = field(metadata=NONNEG)  # a hot pixel's dark current
    # the camera unit: its fixed pattern (PRNU, DSNU, hot pixels) is drawn from this seed, not
    # the run's, so one camera keeps its pattern across runs
    sensor_seed: int = field(metadata={"min": 0})


@dataclass(frozen=True)
class AirframeConfig:
    """The vehicle as the renderer draws it (blender/vehicle.py): a '+' quadrotor whose arms
    are ``vehicle.arm_length_m`` long and ``vehicle.arm_thickness_m`` wide, at the true pose of
    every frame, its propellers turning at the recorded rotor speeds."""

    enabled: bool  # false: no vehicle in the world (no shadow)
    propeller_diameter_m: float = field(metadata=POS)
    propeller_chord_m: float = field(metadata=POS)  # a blade's width
    motor_diameter_m: float = field(metadata=POS)
    motor_height_m: float = field(metadata=POS)
    body_size_m: tuple[float, float, float]  # the central box, x y z
    housing_size_m: tuple[float, float, float]  # the camera's, its bottom face at the camera
    albedo: float = field(metadata={"min": 0.0, "max": 1.0})  # frame and motors (carbon, plastic)
    # the propellers' shadow over an exposure: average, its exact time average (a disc each,
    # as transparent at each point as the share of the blur window no blade covers it: no
    # sampling noise); sampled, the blades at each path's instant (a few samples a pixel make
    # it a speckle). A rolling shutter is always sampled (each row has its own window).
    propeller_shadow: Literal["average", "sampled"] = "average"


@dataclass(frozen=True)
class BoardConfig:
    """Printed chessboard landmark lying flat at the world origin."""

    squares_x: int = field(metadata={"min": 3})  # along x_W (the long side)
    squares_y: int = field(metadata={"min": 3})
    square_m: float = field(metadata=POS)
    margin_m: float = field(metadata=NONNEG)  # the print's white border around the squares
    thickness_m: float = field(metadata=NONNEG)
    roughness: float = field(metadata={"min": 0.0, "max": 1.0})
    # the print's gloss: Principled BSDF "Specular IOR Level" (0.5: a dielectric's own 4 %
    # Fresnel reflectance, 0: Lambertian, as an unlit game-engine texture)
    specular_level: float = field(metadata={"min": 0.0, "max": 1.0})
    black_albedo: float = field(metadata={"min": 0.0, "max": 1.0})
    white_albedo: float = field(metadata={"min": 0.0, "max": 1.0})
    # the toner's sheen on the black squares (laser toner is glossier than the paper): its
    # "Specular IOR Level" and roughness
    toner_specular_level: float = field(metadata={"min": 0.0, "max": 1.0})
    toner_roughness: float = field(metadata={"min": 0.0, "max": 1.0})
    # the paper's fibres and flocs: its albedo varies by about this RMS [%] over millimetres
    fibre_pct: float = field(metadata={"min": 0.0, "max": 20.0})
    # the sheet's shape (pipeline.board.board_surface_z_m): its short edges rise by curl_m (a
    # roll's memory, along x), its long edges by sag_m (cupped across, along y), plus seeded
    # bumps of up to waviness_m at waviness_wavelength_m; all 0: a perfect plane
    curl_m: float = field(metadata={"min": 0.0, "max": 0.1})
    sag_m: float = field(metadata={"min": 0.0, "max": 0.1})
    waviness_m: float = field(metadata={"min": 0.0, "max": 0.05})
    waviness_wavelength_m: float = field(metadata=POS)
    shape_seed: int = field(metadata={"min": 0})
    # what the sheet lies on: none (the ground itself), foam_board (a foam core between white
    # paper liners) or cardboard (brown corrugated board); it reaches backing_border_m past the
    # sheet on every side, backing_thickness_m thick, flat under the sheet (a curled sheet's
    # edges lift off it); world.ground_offset_m must exceed it and the sheet together
    backing: Literal["none", "foam_board", "cardboard"]
    backing_thickness_m: float = field(metadata=NONNEG)
    backing_border_m: float = field(metadata=NONNEG)

    @property
    def stack_m(self) -> float:
        """The print's top above the ground it lies on [m]: the sheet and its backing."""
        return self.thickness_m + (self.backing_thickness_m if self.backing != "none" else 0.0)

    @property
    def sheet_half_sides_m(self) -> tuple[float, float]:
        """Half sides (x_W, y_W) [m] of the printed sheet (squares and margin)."""
        return (self.squares_x * self.square_m / 2.0 + self.margin_m,
                self.squares_y * self.square_m / 2.0 + self.margin_m)  # fmt: skip

    @property
    def footprint_half_sides_m(self) -> tuple[float, float]:
        """Half sides (x_W, y_W) [m] of what lies on the ground: the sheet, or its backing
        (``backing_border_m`` wider each side) where it has one."""
        hx, hy = self.sheet_half_sides_m
        border = self.backing_border_m if self.backing != "none" else 0.0
        return hx + border, hy + border

    @property
    def flat(self) -> bool:
        """The sheet is a plane (no curl, sag or waviness)."""
        return self.curl_m == 0.0 and self.sag_m == 0.0 and self.waviness_m == 0.0

    @property
    def inner_corners(self) -> tuple[int, int]:
        """OpenCV pattern size ``(columns, rows)`` of inner corners."""
        return (self.squares_x - 1, self.squares_y - 1)


#: the kerb's width and height [m] (a road's kerb stone: 15 cm by 12 cm above the road)
CURB_SIZE_M = (0.15, 0.12)


@dataclass(frozen=True)
class WorldConfig:
    """Ground and daylight around the board."""

    ground_size_m: float = field(metadata=POS)
    # the surface (blender/ground.py): asphalt, concrete slabs with saw-cut joints, a lawn of
    # 3-D grass tufts on soil, loose gravel, an indoor floor of tiles
    ground_texture: Literal["asphalt", "concrete", "grass", "gravel", "floor"]
    ground_texture_scale: float = field(metadata=POS)
    ground_roughness: float = field(metadata={"min": 0.0, "max": 1.0})
    ground_offset_m: float = field(metadata=POS)  # ground top below the board's top (z = 0)
    ground_seed: int = field(metadata={"min": 0})  # the ground's pattern, cracks and grass
    # 0..1: stains, patches of repair and cracks (0: a clean new surface)
    ground_wear: float = field(metadata={"min": 0.0, "max": 1.0})
    # a painted line along x_W at y_W = -offset [m] (0: none)
    ground_marking_offset_m: float = field(metadata=NONNEG)
    # the disc about the board [m] that holds the clutter and the grass's tufts (beyond it,
    # the surface's texture alone: no flight of the trajectories sees past 7 m)
    detail_radius_m: float = field(metadata=POS)
    # pipeline/clutter.py: objects a square metre (stones, leaves, twigs, boxes, cones), their
    # seed, and how many leaves and twigs lie on the printed squares (occluders on purpose)
    clutter_density_m2: float = field(metadata=NONNEG)
    clutter_seed: int = field(metadata={"min": 0})
    clutter_on_board: int = field(metadata={"min": 0, "max": 50})
    # a concrete kerb (CURB_SIZE_M) along x_W, its near face at y_W = +distance [m] (0: none)
    curb_distance_m: float = field(metadata=NONNEG)
    grass_tufts_m2: float = field(metadata=NONNEG)  # tufts a square metre on grass ground
    # daylight: the sun and sky below; indoor: a hall's ceiling of LED panels, no sun or sky
    lighting: Literal["daylight", "indoor"]
    indoor_ceiling_m: float = field(metadata=POS)  # the panels' height above the board
    indoor_panel_spacing_m: float = field(metadata=POS)  # a square grid of 1.2 x 0.3 m panels
    # the panels' irradiance on the floor under them [W/m²] (in the sun's units: 3 W/m² is a
    # sunny day's ~100,000 lux, so 0.03 is a well-lit hall's ~1,000 lux)
    indoor_irradiance_W_m2: float = field(metadata=POS)
    # the walls' and ceiling's bounce light: a uniform radiance of this fraction of the panels'
    indoor_ambient: float = field(metadata={"min": 0.0, "max": 1.0})
    # the sun's elevation and azimuth (from +x_W, north, towards +y_W) [deg]: as given
    # (sun_position: angles) or computed from the site and the local time (clock: pipeline/sun.py;
    # the run's config.yaml then records the computed angles)
    sun_elevation_deg: float = field(metadata={"min": 0.0, "max": 90.0})
    sun_azimuth_deg: float
    sun_position: Literal["angles", "clock"]
    site_latitude_deg: float = field(metadata={"min": -90.0, "max": 90.0})  # north positive
    site_longitude_deg: float = field(metadata={"min": -180.0, "max": 180.0})  # east positive
    date: str  # YYYY-MM-DD, local
    local_time: str  # HH:MM or HH:MM:SS
    utc_offset_h: float = field(metadata={"min": -12.0, "max": 14.0})  # the zone, east positive
    sun_strength_W_m2: float = field(metadata=NONNEG)
    # white: the sun lamp gives sun_strength_W_m2, white; air_mass: that is the zenith sun's,
    # and a lower sun's light crosses more air, weaker and warmer (pipeline/sun.py)
    sun_colour: Literal["white", "air_mass"]
    sun_angle_deg: float = field(metadata=NONNEG)  # angular diameter: shadow softness
    sky_strength: float = field(metadata=NONNEG)
    # physical: Blender's multiple-scattering sky texture; uniform: a sky of the same
    # irradiance on open horizontal ground, one radiance everywhere (docs/rendering.md "Sky")
    sky_model: Literal["physical", "uniform"]
    # clouds (pipeline.board.cloud_mask): the fraction of the ground in their shadow, the
    # fraction of the sun a cloud stops, the size of their pattern on the ground, their
    # shadow's drift over the ground, the pattern's seed; 0 cover: a clear sky
    cloud_cover: float = field(metadata={"min": 0.0, "max": 1.0})
    cloud_opacity: float = field(metadata={"min": 0.0, "max": 1.0})
    cloud_scale_m: float = field(metadata=POS)
    cloud_velocity_m_s: tuple[float, float]
    cloud_seed: int = field(metadata={"min": 0})

    def __post_init__(self) -> None:
        """With ``sun_position: clock``, the sun's angles from the site and the local time."""
        if self.sun_position != "clock":
            return
        try:
            when = parse_local_time(self.date, self.local_time, self.utc_offset_h)
        except ValueError:
            raise ConfigError(
                f"world.date, world.local_time: {self.date!r} {self.local_time!r} is not a "
                "date YYYY-MM-DD and a time HH:MM[:SS]"
            ) from None
        pos = solar_position(self.site_latitude_deg, self.site_longitude_deg, when)
        if pos.elevation_deg <= 0.0 and self.lighting == "daylight":
            raise ConfigError(
                f"world: the sun is below the horizon ({pos.elevation_deg:.1f}°) on {self.date} "
                f"at {self.local_time} (UTC{self.utc_offset_h:+g} h) at latitude "
                f"{self.site_latitude_deg:g}°, longitude {self.site_longitude_deg:g}°: choose "
                "a daytime, or world.lighting: indoor"
            )
        object.__setattr__(self, "sun_elevation_deg", round(max(pos.elevation_deg, 0.0), 6))
        object.__setattr__(self, "sun_azimuth_deg", round(pos.world_azimuth_deg, 6))


@dataclass(frozen=True)
class RenderPreset:
    """Cycles settings of one render preset."""

    width_px: int = field(metadata={"min": 16})
    height_px: int = field(metadata={"min": 16})
    samples: int = field(metadata={"min": 1})
    # sobol: Cycles' tabulated Sobol (each pixel's samples stratified, pixels independent);
    # blue_noise: the same, with the error spread to high spatial frequencies between pixels
    sampling_pattern: Literal["sobol", "blue_noise"]
    adaptive_threshold: float = field(metadata=NONNEG)  # 0 disables adaptive sampling
    denoiser: Literal["none", "openimagedenoise"]
    pixel_filter: Literal["box", "gaussian", "blackman_harris"]
    pixel_filter_width_px: float = field(metadata={"gt": 0.0})
    texture_interpolation: Literal["Closest", "Linear", "Cubic", "Smart"]
    # 0: the board's squares are mesh faces (exact edges, antialiased by the samples); N > 0:
    # its printed face is one image of N texels a square sampled by texture_interpolation, as
    # a game engine draws it (docs/rendering.md "The board as an image")
    board_texels_per_square: int = field(metadata={"min": 0, "max": 4096})
    max_bounces: int = field(metadata={"min": 0})
    motion_blur: bool
    # the exposure time [s] (with motion_blur); the renderer's blur window is this plus the
    # rolling read-out (camera.readout_ms)
    shutter_s: float = field(metadata=NONNEG)
    exposure_ev: float
    view_transform: Literal["Standard", "AgX", "Filmic", "Raw"]
    depth: bool  # write the metric depth EXR
    # OpenImageDenoise's modes (Blender's defaults: accurate, high): the prefilter denoises the
    # albedo and normal guides first (none: they are clean, as at one sample); quality trades
    # the network's size for time
    denoiser_prefilter: Literal["accurate", "fast", "none"] = "accurate"
    denoiser_quality: Literal["high", "balanced", "fast"] = "high"
    # ground-truth passes (docs/rendering.md "Ground-truth passes"): class and instance
    # segmentation (seg0, inst0), normals in the camera frame (normal0), the motion field to the
    # previous and the next frame (flow0); segmentation and flow need depth
    segmentation: bool = False
    normals: bool = False
    flow: bool = False
    # each pixel rendered as supersample x supersample sub-pixels and brought back by
    # pipeline.supersample (their mean colour; depth, normals, ids by the surfaces they see): at
    # one sample an ordered grid of point samples in every pixel, an antialiasing without the
    # samples' noise along the edges (docs/rendering.md "Supersampling")
    supersample: int = field(default=1, metadata={"min": 1, "max": 4})
    # the physical sky's light on diffuse bounces: sampled, the sky itself (its direction on
    # tilted and shaded faces, and one sample's noise of it); mean, its cosine-weighted mean
    # radiance from every direction (the same light on open horizontal ground, the print's,
    # without that noise; camera and glossy rays still see the sky). docs/rendering.md "Sky";
    # no effect on the uniform sky
    sky_light: Literal["sampled", "mean"] = "sampled"


@dataclass(frozen=True)
class RenderConfig:
    preset: str  # the preset used when --preset is not given
    presets: dict[str, RenderPreset]
    # where Cycles renders: auto, a GPU Cycles can use (OptiX, CUDA, HIP, oneAPI, Metal) if
    # there is one, else the CPU; gpu: a GPU or a one-line error; cpu
    device: Literal["auto", "cpu", "gpu"]

    def validate(self) -> None:
        if self.preset not in self.presets:
            raise ValueError(
                f"preset {self.preset!r} is not one of the presets ({', '.join(self.presets)})"
            )
