# The fast-preset scale bias (docs/known-issues.md): a still hover 2.95 m above the board at
# 640 x 360 (27.1 px squares), Cycles against the ideal reference image, each through the
# corner refiner without and with its blur. make sweep CONFIG=configs/sweep-scale-bias.yaml
# (31 fast frames and 31 ideal ones: a few minutes on 2 cores).
sweep:
  trajectory: hover
  duration_s: 3.0
  seeds: [0]
  preset: fast
  calibration: synthetic
  ideal_samples: 256           # corners within 0.004 px of the truth (tests/test_ideal_render.py)
base:
  board: {curl_m: 0.0, sag_m: 0.0, waviness_m: 0.0}   # measured on a flat print (before the sheet had a shape)
  sim: {altitude_m: 2.95}
  # the paper's still air and ideal motors: every frame of the hover sees the same view
  disturbances:
    wind: {mean_W_m_s: [0.0, 0.0, 0.0], turbulence: none}
    motors: {time_constant_s: 0.0, thrust_noise_frac: 0.0}
  sensors: {accel: {turn_on_bias_std: 0.0}, gyro: {turn_on_bias_std: 0.0}}
  estimators: {ekf: {initialisation: truth}}
  # the ideal camera: no exposure time, Blender's own encoding, no latency
  render: {presets: {fast: {supersample: 1, adaptive_threshold: 0.05, denoiser: none, texture_interpolation: Linear, board_texels_per_square: 0, samples: 8, motion_blur: false, shutter_s: 0.0}}}  # fast until 2026-12-18
  imaging: {enabled: false}
  vision: {latency_ms: 0.0}
settings:
  - name: Cycles, raw refiner
    set: {vision: {subpix_blur_px: 0.0}}
  - name: Cycles, refiner on a 1.5 px Gaussian
    set: {vision: {subpix_blur_px: 1.5}}
  - name: Cycles, refiner on a 2 px Gaussian
    set: {vision: {subpix_blur_px: 2.0}}
  - name: Cycles, refiner on a 3 px Gaussian
    set: {vision: {subpix_blur_px: 3.0}}
  - name: ideal, raw refiner
    renderer: ideal
    set: {vision: {subpix_blur_px: 0.0}}
  - name: ideal, refiner on a 1.5 px Gaussian
    renderer: ideal
    set: {vision: {subpix_blur_px: 1.5}}
  - name: Cycles, uniform sky, refiner on a 1.5 px Gaussian
    set: {world: {sky_model: uniform}}
  - name: Cycles, Blackman-Harris 1.5 px (fast before 2026-12-17), refiner on a 1.5 px Gaussian
    set: {render: {presets: {fast: {pixel_filter: blackman_harris, pixel_filter_width_px: 1.5}}}}
