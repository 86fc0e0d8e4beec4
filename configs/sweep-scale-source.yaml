# Where Cycles' part of the fast-preset scale bias comes from (docs/known-issues.md): the still
# hover of configs/sweep-scale-bias.yaml, Blackman-Harris 1.5 px (whose ideal image reads
# +0.001 %: no pixel-locking left), 8 to 256 samples without adaptive stopping. A scale error
# that falls with the samples is render noise; one that stays is the camera's geometry.
# make sweep CONFIG=configs/sweep-scale-source.yaml (≈ 25 min on 2 cores).
sweep:
  trajectory: hover
  duration_s: 0.5              # 6 frames of one still view
  seeds: [0]
  preset: fast
  calibration: synthetic
  ideal_samples: 256
base:
  board: {curl_m: 0.0, sag_m: 0.0, waviness_m: 0.0}   # measured on a flat print (before the sheet had a shape)
  sim: {altitude_m: 2.95}
  disturbances:
    wind: {mean_W_m_s: [0.0, 0.0, 0.0], turbulence: none}
    motors: {time_constant_s: 0.0, thrust_noise_frac: 0.0}
  sensors: {accel: {turn_on_bias_std: 0.0}, gyro: {turn_on_bias_std: 0.0}}
  estimators: {ekf: {initialisation: truth}}
  render: {presets: {fast: {supersample: 1, denoiser: none, texture_interpolation: Linear, board_texels_per_square: 0, samples: 8, motion_blur: false, shutter_s: 0.0, adaptive_threshold: 0.0,  # the former fast where unset
                            pixel_filter: blackman_harris, pixel_filter_width_px: 1.5}}}
  imaging: {enabled: false}
  vision: {latency_ms: 0.0}
settings:
  - name: Cycles 8 samples
    set: {}
  - name: Cycles 32 samples
    set: {render: {presets: {fast: {samples: 32}}}}
  - name: Cycles 128 samples
    set: {render: {presets: {fast: {samples: 128}}}}
  - name: Cycles 256 samples, uniform sky
    set: {render: {presets: {fast: {samples: 256}}}, world: {sky_model: uniform}}
  - name: ideal reference
    renderer: ideal
    set: {}
