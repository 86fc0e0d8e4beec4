# Putting the fast-preset scale bias's render-noise part where it lives: the still hover of
# configs/sweep-scale-bias.yaml (31 frames), today's `fast` (8 samples, adaptive 0.05, box
# 1 px) against more samples, where the adaptive sampler may spend them on the board's edges,
# with the physical and the uniform sky (whose flat print converges at once).
# make sweep CONFIG=configs/sweep-scale-fix.yaml (≈ 10 min on 2 cores).
sweep:
  trajectory: hover
  duration_s: 3.0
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
  render: {presets: {fast: {supersample: 1, adaptive_threshold: 0.05, denoiser: none, texture_interpolation: Linear, board_texels_per_square: 0, samples: 8, motion_blur: false, shutter_s: 0.0}}}  # fast until 2026-12-18
  imaging: {enabled: false}
  vision: {latency_ms: 0.0}
settings:
  - name: fast (8 samples, adaptive 0.05)
    set: {}
  - name: 16 samples, adaptive 0.05
    set: {render: {presets: {fast: {samples: 16}}}}
  - name: 32 samples, adaptive 0.01
    set: {render: {presets: {fast: {samples: 32, adaptive_threshold: 0.01}}}}
  - name: uniform sky, 32 samples, adaptive 0.01
    set: {world: {sky_model: uniform},
          render: {presets: {fast: {samples: 32, adaptive_threshold: 0.01}}}}
  - name: ideal reference
    renderer: ideal
    set: {}
