# The paper's idealised conditions, for the reproduction (make paper uses this file): still air,
# instantaneous noiseless motors, the controller flying on the true state, the integrators and
# filters started on the truth, Table II's sensors without a turn-on bias, and the paper's
# reading of eq. 8 (the step k-1 → k integrates the accelerometer sample stamped k).
# It reproduces the flights, the sensor data and every synthetic-vision score of the code before
# the realistic flight to the digit (tests/test_flight_realism.py). On rendered frames the ekf
# differs on purpose: its vision covariance is the PnP one without the former tuned 1 mm /
# 0.2 mrad term (estimators.ekf.vision_model_*_std, now 0 in both profiles).
disturbances:
  wind: {mean_W_m_s: [0.0, 0.0, 0.0], turbulence: none}
  motors: {time_constant_s: 0.0, thrust_noise_frac: 0.0}
  vibration: {accel_amplitude_m_s2: 0.0, gyro_amplitude_rad_s: 0.0}
# Table II's ideal sensors: no turn-on bias, scale factor, misalignment, g-sensitivity, hard or
# soft iron; GPS errors white at 1.71 m and 0.5 m/s
sensors:
  accel: {turn_on_bias_std: 0.0, scale_factor_std: 0.0, cross_axis_std: 0.0}
  gyro: {turn_on_bias_std: 0.0, scale_factor_std: 0.0, cross_axis_std: 0.0, g_sensitivity_std: 0.0}
  mag: {turn_on_bias_std: 0.0, scale_factor_std: 0.0, cross_axis_std: 0.0}
  gps: {position_std_m: 1.71, correlation_time_s: 0.0, white_position_std_m: 0.0, velocity_std_m_s: 0.5}
controller:
  feedback: truth
estimators:
  conventional: {accel_sample: current}
  # the paper's filter knew its sensors: the simulator's own figures, and its board as a
  # perfect plane; its synthetic vision sees the exact K (no calibration error)
  ekf: {initialisation: truth, tuning: simulator, board_shape_std_m: [0.0, 0.0, 0.0]}
  synthetic_vision: {calibration_std_px: [0.0, 0.0, 0.0, 0.0]}
# the ideal camera: no lens distortion, global shutter, exact mounting and timing, no latency,
# Blender's own noiseless encoding
camera:
  mount_error_euler321_deg: [0.0, 0.0, 0.0]
  mount_error_m: [0.0, 0.0, 0.0]
  time_offset_ms: 0.0
  readout_ms: 0.0
  distortion_k1_k2_p1_p2_k3: [0.0, 0.0, 0.0, 0.0, 0.0]
imaging: {enabled: false}
airframe: {enabled: false}    # the paper's world has no vehicle in it (no shadow)
vision: {latency_ms: 0.0, calibration: {target_std_m: 0.0}}   # and a perfect target
# the paper's game engine (Panda3D) drew the board as a texture lit evenly: the uniform sky of
# the same irradiance and a Lambertian print, whose light the one sample of `paper` gets without
# the noise of sampling a gloss (docs/rendering.md "One sample, as a game engine draws")
# and a flat world: a clean ground with nothing on it (no wear, line, clutter or kerb), the
# sheet lying on it with no backing
world: {sky_model: uniform, ground_wear: 0.0, ground_marking_offset_m: 0.0,
        clutter_density_m2: 0.0, curb_distance_m: 0.0, ground_offset_m: 0.002}
board: {specular_level: 0.0, toner_specular_level: 0.0, fibre_pct: 0.0,   # a perfect plane
        curl_m: 0.0, sag_m: 0.0, waviness_m: 0.0, backing: none}
# `fast` draws as `paper` does at its 640 x 360: one sample, the board an image of 16 texels a
# square, and no denoiser (the one sample of this scene has no noise to remove; within 10 % of
# `high`'s settings there at 3 m and 5 m; docs/rendering.md "Choosing the presets")
render:                       # no exposure time at fast and paper (high: the former 4 ms)
  presets:
    fast: {motion_blur: false, shutter_s: 0.0, samples: 1, supersample: 1, adaptive_threshold: 0.0,
           board_texels_per_square: 16, texture_interpolation: Cubic, denoiser: none}
    paper: {motion_blur: false, shutter_s: 0.0}
    high: {motion_blur: true, shutter_s: 0.004}
