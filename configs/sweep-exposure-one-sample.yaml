# One sample under a 2 ms exposure on a moving flight: one Cycles sample draws each pixel at its
# own instant of the exposure (noise along the motion, not blur), which `fast`'s denoiser
# smooths and `paper`'s drawing does not. The first second of the `aggressive` lemniscate
# (≈ 1 m/s over the board) at fast's 640 x 360 and paper's 1080p, with and without the
# exposure, against the former 16 (fast) and 8 (paper) samples of the mesh board and the ideal
# image; the render alone (global shutter, no sensor model, no latency).
# make sweep CONFIG=configs/sweep-exposure-one-sample.yaml (≈ 10 min on 2 cores).
sweep:
  trajectory: aggressive
  duration_s: 1.0             # 11 frames
  seeds: [0]
  preset: fast
  calibration: synthetic
base:
  render: {presets: {fast: {samples: 1, supersample: 1, denoiser: openimagedenoise, denoiser_quality: high, denoiser_prefilter: accurate}}}  # fast as it was measured here (2026-12-18 to 12-22)
  board: {curl_m: 0.0, sag_m: 0.0, waviness_m: 0.0}   # measured on a flat print (before the sheet had a shape)
  camera: {readout_ms: 0.0, time_offset_ms: 0.0}
  imaging: {enabled: false}
  vision: {latency_ms: 0.0}
settings:
  - name: fast, 2 ms exposure (configs/default.yaml)
    set: {}
  - name: fast, no exposure
    set: {render: {presets: {fast: {motion_blur: false, shutter_s: 0.0}}}}
  - name: former fast (16 samples, mesh board), 2 ms exposure
    set: {render: {presets: {fast: {samples: 16, adaptive_threshold: 0.05, denoiser: none,
                                    texture_interpolation: Linear, board_texels_per_square: 0}}}}
  - name: former fast, no exposure
    set: {render: {presets: {fast: {samples: 16, adaptive_threshold: 0.05, denoiser: none,
                                    texture_interpolation: Linear, board_texels_per_square: 0,
                                    motion_blur: false, shutter_s: 0.0}}}}
  - name: ideal reference (box 1 px), 2 ms exposure
    renderer: ideal
    set: {}
  - name: 1080p, paper, 2 ms exposure (configs/default.yaml)
    set: {render: {presets: {fast: {width_px: 1920, height_px: 1080, denoiser: none,
                                    board_texels_per_square: 64, max_bounces: 4}}}}
  - name: 1080p, paper, no exposure
    set: {render: {presets: {fast: {width_px: 1920, height_px: 1080, denoiser: none,
                                    board_texels_per_square: 64, max_bounces: 4,
                                    motion_blur: false, shutter_s: 0.0}}}}
  - name: 1080p, former paper (8 samples, mesh board), 2 ms exposure
    set: {render: {presets: {fast: {width_px: 1920, height_px: 1080, denoiser: none,
                                    samples: 8, texture_interpolation: Smart,
                                    board_texels_per_square: 0, max_bounces: 4}}}}
