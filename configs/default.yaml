# Every default of the project. A file given with --config overlays this one key by key.
# Units are SI unless the key says otherwise; frames are in the key names (see README).
# The defaults fly a realistic flight (wind, motor lag, estimate feedback, cold-started filter);
# configs/paper.yaml switches back to the paper's idealised conditions (make paper uses it).
seed: 0

sim:
  rate_hz: 100.0              # f_s, paper Table I
  camera_every_n_steps: 10    # vision every N steps: 10 Hz (paper §5)
  altitude_m: 3.0             # hover set-point above the board: inner corners stay in view
  dynamics_substeps: 2        # RK4 substeps per 10 ms system step
  max_steps: 1000000          # longest flight (2.8 h at 100 Hz): a run holds ~1.5 kB per step

vehicle:                      # Gyrofly-UFABC, paper Table I
  mass_kg: 1.03
  arm_length_m: 0.26
  arm_thickness_m: 0.05
  inertia_diag_kg_m2: [16.83e-3, 16.83e-3, 28.34e-3]
  inertia_offdiag_kg_m2: [0.0, 0.0, 0.0]   # J_xy, J_xz, J_yz
  rotor_inertia_kg_m2: 5.0e-5
  thrust_coeff_N_s2: 1.435e-5
  torque_coeff_N_m_s2: 2.408e-7
  drag_coeff: 1.1
  air_density_kg_m3: 1.225
  gravity_m_s2: 9.81
  motor_force_min_N: 0.0
  motor_force_max_N: 6.0      # thrust-to-weight 2.4
  translational_drag: true
  rotational_drag: true
  gyroscopic: true

disturbances:                 # docs/flight.md; all off in configs/paper.yaml (still air)
  wind:
    mean_W_m_s: [2.0, 1.0, 0.0]   # 2.2 m/s: Beaufort 2, "light breeze" (1.6-3.3 m/s)
    turbulence: mean_wind     # Dryden, MIL-F-8785C §3.7 low altitude, intensity from the mean
                              # wind (W20 by the standard's log profile; or light = W20 15 kt)
    min_airspeed_m_s: 1.0     # the Dryden forms need V > 0: turbulence advected at max(|mean|, V)
  motors:
    time_constant_s: 0.03     # brushless ESC + 8-10 in propeller: thrust stands give 20-60 ms
    thrust_noise_frac: 0.01   # ≈ 1 % RMS thrust ripple on a thrust stand
  vibration:                  # optional: unfiltered airframe vibration at the rotor frequency
    accel_amplitude_m_s2: 0.0 # soft-mounted flight controllers see ≈ 0.5-3 m/s^2 (set > 0 to add)
    gyro_amplitude_rad_s: 0.0

sensors:                      # paper Table II's noise, and the errors of a datasheet
  bias_model: random_walk     # or per_step (the paper's literal reading; see README)
  # turn_on_bias_std: per-axis σ of the power-on bias. BMI088 class: zero-g offset ±20 mg
  # (0.2 m/s^2) and zero-rate offset ±1 °/s (17 mrad/s) before calibration; σ = half of that.
  # scale_factor_std / cross_axis_std: σ of each axis' sensitivity error and of each
  # off-diagonal term (misalignment); g_sensitivity_std: σ of each term of the gyro's G.
  # BMI088 class: accel sensitivity ±2 %, cross-axis ±1 %; gyro sensitivity ±1 %, cross-axis
  # ±1 %, g-sensitivity 0.1 °/s/g (1.8e-4 rad/s per m/s^2); σ = half of the ± figure.
  accel: {noise_std: 0.1, bias_drift: 0.001, initial_bias_max_frac: 0.01, turn_on_bias_std: 0.1,
          scale_factor_std: 0.01, cross_axis_std: 0.005}
  gyro: {noise_std: 0.035, bias_drift: 0.0003, initial_bias_max_frac: 0.01, turn_on_bias_std: 0.005,
         scale_factor_std: 0.005, cross_axis_std: 0.005, g_sensitivity_std: 0.00009}
  # the compass after a hard/soft-iron calibration on the vehicle: residual hard iron 10 mG
  # (turn_on_bias_std), soft iron 2 % per axis and 1 % cross-axis (a 3-axis AMR part, IST8310 class)
  mag: {noise_std: 15.0, bias_drift: 0.15, initial_bias_max_frac: 0.01, turn_on_bias_std: 10.0,
        scale_factor_std: 0.02, cross_axis_std: 0.01}
  mag_field_W_mG: [178.0, 0.0, 144.0]   # ≈ UFABC (Santo André): 229 mG, inclination -39° (up)
  # A u-blox M8 class receiver, standalone (no SBAS/RTK): 2.5 m CEP horizontal ≈ 2.1 m σ per
  # axis, wandering with a correlation time of about a minute (Gauss-Markov), fix-to-fix jitter
  # of a few decimetres; velocity 0.05 m/s (50 %) ≈ 0.1 m/s σ with multipath
  gps: {rate_hz: 10.0, position_std_m: 2.1, correlation_time_s: 60.0, white_position_std_m: 0.3,
        velocity_std_m_s: 0.1}

controller:
  kind: ppo                   # ppo (the trained policy, paper §3) or classical (LQR about hover)
  lqr:
    q_position: 4.0
    q_velocity: 2.0
    q_angle: 10.0
    q_rate: 0.5
    q_yaw: 4.0
    r_force: 1.0
    max_position_error_m: 1.5  # position error fed to the LQR is clipped to this norm
    max_velocity_error_m_s: 2.0
  ppo_policy: pipeline/controllers/ppo_policy.npz
  feedback: truth             # or estimate: the online gps_ekf flies it (GPS-only: 0.2-0.5 m wander)
  estimate_init_attitude_std_rad: 0.02   # the online filter has levelled before take-off (≈ 1°)
  # feedback: vision: with no pose taken after search_after_s, climb search_climb_m and fly a
  # spiral about the set-point until the board's pose is taken (docs/flight.md "Vision in the
  # loop"): at 6 m the view is 4.8 x 2.7 m, the whole board in it over a 4.0 x 1.9 m patch, so
  # turns 1.6 m apart miss nothing; search_spacing_m: 0 turns it off
  search_spacing_m: 1.6
  search_speed_m_s: 1.2
  search_after_s: 1.0
  search_radius_m: 4.0
  search_climb_m: 3.0

camera:                       # paper §4
  sensor_width_mm: 36.0
  sensor_height_mm: 24.0      # fitted horizontally: 16:9 frames crop it vertically
  focal_length_mm: 45.0
  R_B_C_euler321_deg: [180.0, 0.0, 0.0]   # pointing straight down, image x along body x
  p_B_C_m: [0.0, 0.0, -0.05]
  clip_start_m: 0.05
  clip_end_m: 200.0
  # as mounted vs nominal (C frame; estimators use the nominal T_B_C): 0, a mount calibrated
  # (Kalibr camera-IMU); the 0.2° of an uncalibrated bracket is studied in configs/sweep-camera.yaml
  mount_error_euler321_deg: [0.0, 0.0, 0.0]
  mount_error_m: [0.0, 0.0, 0.0]
  time_offset_ms: 0.0         # frame stamped t exposed at t + δ (Kalibr's timeshift_cam_imu): 0, a
                              # camera hardware-triggered by the flight controller and stamped at
                              # mid-exposure; a free-running USB camera is off by 5-30 ms
  readout_ms: 0.0             # rolling-shutter read-out, first to last row: 0, the IMX264 class
                              # is a global-shutter sensor (Sony Pregius); CMOS phone-class: 10-30
  distortion_k1_k2_p1_p2_k3: [0.0, 0.0, 0.0, 0.0, 0.0]   # radtan lens (needs imaging.enabled);
                              # 0 until the renderer overscans (a barrel lens shows black corners)
  # more cameras of cam0's lens, sensor, shutter and clock, rendered beside it (mav0/cam1, ...;
  # docs/rendering.md "More cameras"): a stereo partner on cam0's right (+x_C), this far; 0: none
  stereo_baseline_m: 0.0
  forward_camera: false       # a forward-looking camera, the next camN: its axis along the body's
  forward_tilt_deg: 20.0      # +x pitched down by this, at forward_p_B_C_m (in front of the body,
  forward_p_B_C_m: [0.10, 0.0, -0.045]   # under the front arm: it sees none of the vehicle)

imaging:                      # the image sensor on the linear render (pipeline/imaging.py)
  enabled: true               # the frames go through this sensor model (and the linear radiance
                              # is kept: mav0/cam0/linear, 2.4 MB a fast frame, 21 MB at 1080p)
  full_well_e: 10500.0        # Sony IMX264 class (EMVA 1288 data: ≈ 10.5 ke-)
  read_noise_e: 2.5           # same class: ≈ 2-3 e-
  dark_offset_dn: 64.0        # a 12-bit black level
  adc_bits: 12
  iso: 100.0                  # (manual exposure: the gain)
  base_iso: 100.0
  max_iso: 25600.0            # auto exposure's highest gain (ISO 25600: 256 x)
  shot_noise: true
  exposure: auto              # average metering: the gain that brings the auto_percentile of
  auto_percentile: 99.0       # luminance to target_fraction of full scale, the exposure time the
  target_fraction: 0.85       # preset's shutter_s (shutter priority: it bounds the blur)
  reference_radiance: 0.8     # the target level is encoded as this radiance (sRGB 0.906)
  electrons_per_radiance_s: 4.8e+6  # the photon count: electrons a second a unit of radiance;
                              # the default world's white print fills 85 % of the well in 2.5 ms
                              # at ISO 100 (the sunny-16 rule at f/8): its 2 ms frames at ISO ≈ 130
  unblurred_exposure_s: 0.002 # the exposure time of a preset that renders no blur (shutter_s 0)
  exposure_time: preset       # the preset's shutter_s; auto: the camera chooses it for the light
  max_exposure_s: 0.02        # (auto) at most 1/50 s, then it raises the gain (indoors: at 20 ms)
  color_filter: rggb          # a Bayer colour camera (the IMX264 is made in both); mono or rgb
  demosaic: edge_aware        # OpenCV's edge-aware Bayer interpolation; or bilinear
  white_balance: white_patch  # the brightest pixels (the print) made neutral; or none
  white_balance_percentile: 99.0
  vignetting_cos4: true       # natural fall-off: 0.68 in the corners of the 36 mm / 45 mm view
  vignetting_mechanical_start: 0.8   # a housing's window would cut the corners from 0.8 of the
  vignetting_mechanical_depth: 0.0   # half-diagonal by this much; 0: the lens is not vignetted
  olpf_px: 1.0                # the optical low-pass filter: four spots one pixel apart (a
                              # photographic Bayer camera's; many machine-vision cameras: 0)
  prnu_pct: 0.6               # IMX264 class: photo-response non-uniformity ≈ 0.5-1 %
  dsnu_e: 1.5                 # dark-signal non-uniformity ≈ 1-2 e-
  dark_current_e_s: 5.0       # at 25-30 °C
  hot_pixel_fraction: 5.0e-5  # 12 hot pixels in a 640 x 360 frame, 100 at 1080p,
  hot_pixel_e_s: 2.0e+5       # each 400 e- in 2 ms: a speck on a black square
  sensor_seed: 1              # this camera unit's fixed pattern (not the run's seed)
  output_bits: 8
  jpeg_quality: 0             # 0: PNG; else JPEG quality of the encoded frames

airframe:                     # the vehicle the renderer draws (its shadow: docs/rendering.md)
  enabled: true               # arms from vehicle: 0.26 m, 0.05 m wide; propellers at the rotor
  propeller_diameter_m: 0.254 # speeds of the flight (10 in, the paper's 1 kg class)
  propeller_chord_m: 0.025
  motor_diameter_m: 0.035
  motor_height_m: 0.03
  body_size_m: [0.16, 0.16, 0.06]
  housing_size_m: [0.05, 0.05, 0.03]   # the camera's, under the body
  albedo: 0.06                # carbon and black plastic
  propeller_shadow: average   # the blades' exact time average over the exposure (no sampling
                              # noise); sampled: the blades at each path's instant

board:                        # 8 x 6 squares of 0.1 m: 7 x 5 inner corners (≈ A2)
  squares_x: 8
  squares_y: 6
  square_m: 0.1
  margin_m: 0.1
  thickness_m: 0.001
  roughness: 0.85             # a matte print
  specular_level: 0.25        # its weak gloss (0: Lambertian)
  black_albedo: 0.03
  white_albedo: 0.8
  toner_specular_level: 0.5   # laser toner's sheen on the black squares (a dielectric's 4 %)
  toner_roughness: 0.6        # a semi-matte toner: a sun within ~15° of the zenith glares on it
  fibre_pct: 1.5              # the paper's albedo varies by 1.5 % RMS over its fibres and flocs
  curl_m: 0.003               # an A2 sheet off a roll, lying on the ground: its short edges 3 mm
  sag_m: 0.001                # up, its long edges 1 mm, bumps of 0.5 mm (pipeline.camera
  waviness_m: 0.0005          # board_surface_z_m); configs/paper.yaml: a perfect plane
  waviness_wavelength_m: 0.15
  shape_seed: 0
  backing: foam_board         # the sheet lies on a 5 mm foam board (white liners, foam core edge)
  backing_thickness_m: 0.005  # 2 cm wider than the sheet each side; cardboard: brown, corrugated;
  backing_border_m: 0.02      # none: on the ground (then world.ground_offset_m 0.002 will do)

world:
  ground_size_m: 60.0
  ground_texture: asphalt
  ground_texture_scale: 1.0
  ground_roughness: 0.9
  ground_offset_m: 0.0062     # ground top below z = 0: under the 1 mm sheet on its 5 mm backing
                              # and clear of it (0.002 without a backing: no coincident faces)
  ground_seed: 0
  ground_wear: 0.5            # stains, repairs and cracks of a car park's asphalt (0: new)
  ground_marking_offset_m: 1.6   # a painted line 1.6 m off the board's centre, along x_W
  detail_radius_m: 10.0       # clutter and grass tufts within 10 m of the board
  clutter_density_m2: 0.8     # stones, leaves, twigs, a box or a cone: about 2 in a hover's view
  clutter_seed: 0
  clutter_on_board: 0         # leaves and twigs on the printed squares (occluders on purpose)
  curb_distance_m: 2.2        # a kerb along x_W, 2.2 m off the board's centre (0: none)
  grass_tufts_m2: 300.0       # on grass ground: tufts of 12-19 3-D blades a square metre
  lighting: daylight          # or indoor: a hall lit by a ceiling of LED panels (no sun, no sky)
  indoor_ceiling_m: 5.0
  indoor_panel_spacing_m: 2.5
  indoor_irradiance_W_m2: 0.03   # ~1,000 lux, a well-lit hall (the sun's 3 W/m²: ~100,000 lux)
  indoor_ambient: 0.2         # the hall's walls and ceiling: a fifth of the panels' light again
  sun_elevation_deg: 55.0
  sun_azimuth_deg: 30.0
  sun_position: angles        # or clock: the sun's angles from the site, date and local time below
  site_latitude_deg: -23.64   # UFABC, Santo André (the paper's university)
  site_longitude_deg: -46.53
  date: "2026-12-22"
  local_time: "10:00"
  utc_offset_h: -3.0
  sun_strength_W_m2: 3.0
  sun_colour: white           # or air_mass: a lower sun weaker and warmer (docs/rendering.md)
  sun_angle_deg: 0.53
  sky_strength: 0.03            # the physical sky is bright: keep the print's white below 1.0
  sky_model: physical           # or uniform: the same irradiance, no sky noise (docs/rendering.md)
  cloud_cover: 0.0              # clear; 0.3-0.6: scattered clouds whose shadows drift over the
  cloud_opacity: 0.8            # board (a cumulus stops most of the direct sun)
  cloud_scale_m: 20.0           # the size of their pattern on the ground
  cloud_velocity_m_s: [5.0, 2.0]   # their shadows' drift (a wind aloft of 5.4 m/s)
  cloud_seed: 0

render:
  preset: fast
  device: auto                # a GPU where Cycles finds one (OptiX, CUDA, HIP, ...), else the CPU;
                              # gpu: fail without one; cpu (GPU frames are not the CPU's bytes)
  # shutter_s: the exposure time. 2 ms at fast, paper and high: daylight by the sunny-16 rule
  # (1/ISO s at f/16 in sun: ISO 100 at f/8 is 2.5 ms); test: none, a test asks for it
  presets:
    test:                     # tiny frames for the test suite, drawn as the paper profile's fast:
                              # one sample, the board an image of 16 texels a square (Cubic)
      {width_px: 320, height_px: 180, samples: 1, sampling_pattern: sobol,
       adaptive_threshold: 0.0, denoiser: none, pixel_filter: box, pixel_filter_width_px: 1.0,
       texture_interpolation: Cubic, board_texels_per_square: 16, max_bounces: 2,
       motion_blur: false, shutter_s: 0.0, exposure_ev: 0.0, view_transform: Standard,
       depth: true}
    fast:                     # a quick look: each pixel 2 x 2 sub-pixels of one sample, the board
                              # an image of 16 texels a square, no denoiser (the four samples a
                              # pixel it replaced put their noise on every edge, and the
                              # denoiser keeps it there; docs/rendering.md "Supersampling")
      {width_px: 640, height_px: 360, samples: 1, supersample: 2, sampling_pattern: sobol,
       adaptive_threshold: 0.0, denoiser: none, pixel_filter: box,
       pixel_filter_width_px: 1.0, texture_interpolation: Cubic, board_texels_per_square: 16,
       max_bounces: 3, motion_blur: true, shutter_s: 0.002, exposure_ev: 0.0,
       view_transform: Standard, depth: true}
    paper:                    # the paper's 1920 x 1080, drawn as a game engine draws it: one sample
                              # through each pixel's centre, the board an image of 64 texels a square
                              # under Cubic filtering (docs/rendering.md "Choosing the presets"); the
                              # sky's diffuse light its mean (no sky noise at one sample: "Sky")
      {width_px: 1920, height_px: 1080, samples: 1, sampling_pattern: sobol,
       adaptive_threshold: 0.0, denoiser: none, pixel_filter: box,
       pixel_filter_width_px: 1.0, texture_interpolation: Cubic, board_texels_per_square: 64,
       max_bounces: 4, motion_blur: true, shutter_s: 0.002, exposure_ev: 0.0,
       view_transform: Standard, depth: true, sky_light: mean}
    high:                     # reference quality
      {width_px: 1920, height_px: 1080, samples: 128, sampling_pattern: sobol,
       adaptive_threshold: 0.005, denoiser: openimagedenoise, pixel_filter: blackman_harris,
       pixel_filter_width_px: 1.5, texture_interpolation: Smart, board_texels_per_square: 0,
       max_bounces: 8, motion_blur: true, shutter_s: 0.002, exposure_ev: 0.0,
       view_transform: Standard, depth: true}

trajectories:
  hover:                      # paper Table III: 30 s at the set-point
    {kind: hover, duration_s: 30.0, position_range_m: 0.0, velocity_range_m_s: 0.0,
     angle_range_rad: 0.0, rate_range_rad_s: 0.0, survey_amplitude_m: 0.0, survey_period_s: 1.0}
  random:                     # paper Table IV: uniform initial state about the set-point
    {kind: random, duration_s: 15.0, position_range_m: 2.5, velocity_range_m_s: 2.5,
     angle_range_rad: 0.5, rate_range_rad_s: 0.5, survey_amplitude_m: 0.0, survey_period_s: 1.0}
  survey:                     # a lemniscate that sweeps the camera over the board
    {kind: survey, duration_s: 40.0, position_range_m: 0.0, velocity_range_m_s: 0.0,
     angle_range_rad: 0.0, rate_range_rad_s: 0.0, survey_amplitude_m: 1.2, survey_period_s: 20.0}
  aggressive:                 # the lemniscate fast and long (datasets): flown at 1.0 m/s mean,
                              # 1.6 peak, 1.9 m/s^2, 9° tilt, lagging its 1.9 m/s reference
    {kind: survey, duration_s: 60.0, position_range_m: 0.0, velocity_range_m_s: 0.0,
     angle_range_rad: 0.0, rate_range_rad_s: 0.0, survey_amplitude_m: 1.8, survey_period_s: 6.0}

vision:                       # bounded-time detection and PnP (README "Vision")
  budget_ms: 10.0             # no detection stage starts once a frame's work (detect.WORK_MS) is this much
  search_width_px: 480        # full-frame search downscaled to this width (1080p: 1/4)
  target_square_px: 14.0      # with a prior: working scale giving squares this wide
  roi_margin_frac: 0.5        # predicted board footprint grown by this fraction of its size
  min_contrast: 40.0          # grey levels: below it a region is low_contrast
  min_xcorners_frac: 0.75     # verified X-corners needed, as a fraction of the 35
  prior_max_age_s: 0.5        # the last detection predicts the board for this long
  pnp_method: ippe            # ippe, iterative or sqpnp (bench: ippe is the most accurate)
  reproj_max_px: 1.0          # reject poses with a larger reprojection RMS
  ambiguity_ratio: 1.5        # planar twin poses this close in error: the prior decides
  outlier_min_px: 0.2         # PnP drops a corner off by more than max(0.2 px, 5 x the median
  outlier_ratio: 5.0          # residual) and solves again: a leaf or twig over a corner, a
                              # shadow along its edge (0.2: 10 sigma of a clean corner's 0.02 px)
  subpix_blur_px: 1.5         # σ of the Gaussian the corner refiner works on (0: the raw image):
                              # no pixel-locking, no 0.1 % scale bias at 27 px squares (vision.md)
  corner_refiner: edges       # edges: cv2.cornerSubPix checked by each corner's crossing of its
                              # two edges, located robustly along their arms (a shadow's edge does
                              # not pull it); subpix: cv2.cornerSubPix alone (vision.md "Corners")
  edges_tolerance_px: 0.0     # 0: every corner is its crossing (the more precise on rendered and
                              # noisy frames: vision.md "Corners"); more: cornerSubPix kept within
  latency_ms: 20.0            # a pose reaches the ekf this long after its exposure (whole steps):
                              # USB3 transfer of a 1080p frame (≈ 5 ms) + the 10 ms detection
                              # budget + PnP, rounded up to 2 steps; the ekf re-propagates exactly
  calibration:                # paper §4: 70 views of the board
    n_images: 70
    seed: 0
    distance_m: [1.0, 1.8]
    tilt_deg: [5.0, 35.0]
    roll_deg: 30.0
    target_jitter_m: 0.1
    margin_frac: 0.03
    distortion: fixed_zero    # fit used by detection: fixed_zero (the paper) or free (radtan)
    target_std_m: 1.0e-4      # σ of the printed target's corners in its plane, one error for
                              # every view (a laser print's placement, ~0.1 mm; the rendered
                              # print's fibres move them ~0.06 mm): in the fit's covariance

estimators:
  conventional:
    triad_gain: 0.02          # complementary blend of eq. 10 with TRIAD (see README)
    triad_accel_gate: 0.01    # TRIAD only when | |a| - g | <= 1% of g (quasi-static)
    accel_sample: previous    # sample k-1 (the force over k-1 → k) at the mid attitude; paper: current
  ekf:                        # ours: error-state EKF (docs/estimators.md)
    initialisation: sensors   # cold start: TRIAD + first GPS fix + first vision pose; or truth
    # where its sensor noise comes from: datasheet (below: the parts' published figures, not
    # the simulator's values) or simulator (the run's `sensors`: the paper profile)
    tuning: datasheet
    datasheet:
      # BMI088 class with the paper's Table II noise (the vehicle's vibration floor): per-sample σ
      # at 100 Hz, bias random walk [unit/√s], power-on bias σ (half the ± zero offset); the
      # accelerometer's sensitivity ±2 %: σ 1 % per axis, estimated (its scale factors s_a)
      accel: {noise_std: 0.1, bias_rw: 0.001, bias0_std: 0.1, scale_factor_std: 0.01}
      gyro: {noise_std: 0.035, bias_rw: 0.0003, bias0_std: 0.005}
      # the compass: noise, drift and the residual hard iron of its calibration
      mag: {noise_std: 15.0, bias_rw: 0.15, bias0_std: 10.0}
      # u-blox M8 class, standalone: 2.5 m CEP ≈ 2.1 m σ, τ ≈ 60 s; velocity 0.1 m/s
      gps: {position_std_m: 2.1, correlation_time_s: 60.0, white_position_std_m: 0.3,
            velocity_std_m_s: 0.1}
    noise_scale: 1.0          # multiplies every sensor figure above (the tuning table: 0.5, 1, 2)
    triad_attitude_std_rad: 0.3   # P0 of the TRIAD attitude: covers the random start's tilt
    converged_position_m: 0.01    # time to converge: position error stays under this after
    vision_position_std_m: 0.003
    vision_attitude_std_rad: 0.002
    vision_reference_rms_px: 0.3
    vision_reference_width_px: 1920   # the σ above hold at 1920 px; ∝ 1/width for others
    vision_covariance: pnp    # pnp: first-order PnP covariance per frame (frames only); fixed: σ
    vision_model_position_std_m: 0.0      # extra error added to the pnp covariance (none: the
    vision_model_attitude_std_rad: 0.0    # covariance is the PnP Jacobian and the corner noise)
    vision_scale_std: 1.0e-4  # σ of the detector's image-scale bias on rendered frames (relative;
                              # +0.002 to +0.02 % by the samples, one for a whole run: considered
                              # with the intrinsics, docs/estimators.md "Vision covariance")
    # what the filter assumes of the print it flies over: a sheet lying loose on the ground, its
    # short edges curled up, its long ones sagging, the whole lying above the surveyed plane,
    # by amplitudes it does not know: σ [m] of (curl, sag, lift), considered like the
    # intrinsics (docs/estimators.md "The print's shape"); 0 0 0: a rigid, surveyed plane
    board_shape_std_m: [0.003, 0.0015, 0.001]
    gate_probability: 0.9999  # reject vision poses beyond this χ² quantile (Mahalanobis)
    reinit_after_rejections: 10   # this many rejected poses in a row: start again from vision
    use_magnetometer: true
    use_gps: true
  synthetic_vision:           # truth + noise, used only with `evaluate --vision synthetic`
    position_std_m: 0.002
    attitude_std_rad: 0.001
    reference_distance_m: 3.0
    image_margin_px: 10.0
    # the calibration's error of fx, fy, cx, cy at 1920 px (∝ width): OpenCV's σ of a 70-view fit
    calibration_std_px: [0.5, 0.5, 0.3, 0.3]
  evaluation:
    rpe_delta_s: 1.0
    nees_confidence: 0.95
    contact_sheet_frames: 12
    paper_hover_episodes: 4   # 4 x 3001 samples (Table III)
    paper_random_episodes: 7  # 7 x 1501 samples (Table IV)

ppo:                          # PPO training of the motor-force policy (paper §3, README)
  trajectory: random          # initial distribution: the paper's ±2.5 m, ±2.5 m/s, ±0.5 rad, ±0.5 rad/s
  episode_s: 10.0             # truncation; the criterion is judged at the end
  total_timesteps: 40000000   # upper bound: training stops early once the criterion is met
  seed: 0
  n_envs: 128                 # vehicles integrated together (batched dynamics)
  n_steps: 128
  batch_size: 4096
  n_epochs: 5
  learning_rate: 3.0e-4
  learning_rate_final: 3.0e-5 # log-linear decay from learning_rate between the two timesteps
  lr_decay_start: 4000000     # (lr_decay_end <= lr_decay_start: constant learning rate)
  lr_decay_end: 12000000
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  log_std_init: -1.0
  net_arch: [96, 96]          # tanh MLPs for actor and critic: ~21.6k parameters (paper 20,293)
  torch_threads: 1
  reward_scales: [2.0, 0.2, 0.02]   # exp(-|e|/s) terms: far-field guidance to fine precision
  action_penalty: 0.01
  box_position_m: 6.0
  box_velocity_m_s: 10.0
  box_angle_rad: 1.4
  box_rate_rad_s: 15.0
  curriculum_timesteps: 2000000
  curriculum_start: 0.3
  eval_every_timesteps: 500000   # validation (batched dynamics, ~4 s) and checkpoint
  eval_episodes: 200
  eval_seed: 12345
  success_norm: 0.01
  success_fraction: 0.95
