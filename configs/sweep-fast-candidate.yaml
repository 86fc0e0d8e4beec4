# The candidate `fast` (4 samples, no denoiser: docs/results/2026-12-22-fast-cost.md) against
# today's `fast` (1 sample, OpenImageDenoise) and `high`'s settings at 640 x 360, at 1.5 m and
# 5 m, then both candidates as `make render` draws them (2 ms exposure, the sensor model), on the
# first 6 frames of the default hover in today's default world.
# make sweep CONFIG=configs/sweep-fast-candidate.yaml (≈ 15 min on 2 cores).
sweep:
  trajectory: hover
  duration_s: 0.5             # 6 frames
  seeds: [0]
  preset: fast
  calibration: synthetic
base:                         # fast as it was before b07ed65 (1 sample, high/accurate): the rows
                              # below are measured against it
  render: {presets: {fast: {supersample: 1, motion_blur: false, shutter_s: 0.0, samples: 1,
                            denoiser: openimagedenoise, denoiser_quality: high,
                            denoiser_prefilter: accurate}}}
  imaging: {enabled: false}
  vision: {latency_ms: 0.0}
settings:
  - name: 1.5 m, fast (1 sample, OpenImageDenoise)
    set: {sim: {altitude_m: 1.5}}
  - name: 1.5 m, 4 samples, no denoiser
    set: {sim: {altitude_m: 1.5}, render: {presets: {fast: {samples: 4, denoiser: none}}}}
  - name: 1.5 m, high's settings
    set: {sim: {altitude_m: 1.5}, render: {presets: {fast: {samples: 128, adaptive_threshold: 0.005, denoiser: openimagedenoise, pixel_filter: blackman_harris, pixel_filter_width_px: 1.5, max_bounces: 8, texture_interpolation: Smart}}}}
  - name: 5.0 m, fast (1 sample, OpenImageDenoise)
    set: {sim: {altitude_m: 5.0}}
  - name: 5.0 m, 4 samples, no denoiser
    set: {sim: {altitude_m: 5.0}, render: {presets: {fast: {samples: 4, denoiser: none}}}}
  - name: 5.0 m, high's settings
    set: {sim: {altitude_m: 5.0}, render: {presets: {fast: {samples: 128, adaptive_threshold: 0.005, denoiser: openimagedenoise, pixel_filter: blackman_harris, pixel_filter_width_px: 1.5, max_bounces: 8, texture_interpolation: Smart}}}}
  - name: as make render draws them, fast
    set: {render: {presets: {fast: {motion_blur: true, shutter_s: 0.002}}}, imaging: {enabled: true}}
  - name: as make render draws them, 4 samples, no denoiser
    set: {render: {presets: {fast: {motion_blur: true, shutter_s: 0.002, samples: 4, denoiser: none}}}, imaging: {enabled: true}}
