# The world issue's rule for `fast` (its PnP error within 25 % of `high`'s settings at the same
# 640 x 360 on the same frames) on 21 frames a row instead of configs/sweep-fast-rule.yaml's 6:
# at 5 m one frame of 6 decided that sweep's ratio (a 39 mm frame among 2-14 mm ones). The first
# 2 s of the default hover, no exposure time, no sensor model, synthetic calibration, as there.
# `fast` is the preset of configs/default.yaml (2 x 2 sub-pixels of one sample since
# 2026-12-25); the former `fast`, four samples a pixel denoised, is a row of its own; `high`'s
# settings are the high preset's, its mesh board included, but for the denoiser's modes
# (balanced, the fast prefilter: the former fast's, which these rows were first rendered with;
# at 128 samples there is little noise left for the modes to differ on).
# make sweep CONFIG=configs/sweep-fast-rule-long.yaml (≈ 75 min on 2 cores, most of it `high`).
sweep:
  trajectory: hover
  duration_s: 2.0             # 21 frames
  seeds: [0]
  preset: fast
  calibration: synthetic
  baseline: "3 m, high's settings"   # report.md: the 3 m rows against it (the 5 m rows are another flight)
base:
  render: {presets: {fast: {motion_blur: false, shutter_s: 0.0}}}
  imaging: {enabled: false}
  vision: {latency_ms: 0.0}
settings:
  - name: 3 m, fast
    set: {}
  - name: 5 m, fast
    set: {sim: {altitude_m: 5.0}}
  - name: 3 m, the former fast (4 samples, OpenImageDenoise balanced)
    set: {render: {presets: {fast: &former {samples: 4, supersample: 1, denoiser: openimagedenoise, denoiser_quality: balanced, denoiser_prefilter: fast}}}}
  - name: 5 m, the former fast (4 samples, OpenImageDenoise balanced)
    set: {sim: {altitude_m: 5.0}, render: {presets: {fast: *former}}}
  - name: 3 m, high's settings
    set: {render: {presets: {fast: &high {samples: 128, supersample: 1, adaptive_threshold: 0.005, denoiser: openimagedenoise, denoiser_quality: balanced, denoiser_prefilter: fast, pixel_filter: blackman_harris, pixel_filter_width_px: 1.5, max_bounces: 8, texture_interpolation: Smart, board_texels_per_square: 0}}}}
  - name: 5 m, high's settings
    set: {sim: {altitude_m: 5.0}, render: {presets: {fast: *high}}}
  - name: 3 m, fast with the mesh board (no texture filter)
    set: {render: {presets: {fast: {board_texels_per_square: 0}}}}
  - name: 5 m, fast with the mesh board (no texture filter)
    set: {sim: {altitude_m: 5.0}, render: {presets: {fast: {board_texels_per_square: 0}}}}
