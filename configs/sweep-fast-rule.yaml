# `fast` (configs/default.yaml: 4 samples, OpenImageDenoise balanced) against `high`'s settings
# at 640 x 360, at 3 m and 5 m: the world issue's rule (fast's PnP error within 25 % of high's on
# the same frames) with today's detector (docs/results/2026-12-22-fast-cost.md measured it with
# the derivative-centroid refiner: 1.09 x at 3 m, 2.26 x at 5 m). The first 6 frames of the
# default hover, no exposure time, no sensor model, synthetic calibration, as there.
# make sweep CONFIG=configs/sweep-fast-rule.yaml (≈ 20 min on 2 cores, most of it `high`).
sweep:
  trajectory: hover
  duration_s: 0.5             # 6 frames
  seeds: [0]
  preset: fast
  calibration: synthetic
base:
  render: {presets: {fast: {samples: 4, supersample: 1, denoiser: openimagedenoise, denoiser_quality: balanced, denoiser_prefilter: fast, motion_blur: false, shutter_s: 0.0}}}
  imaging: {enabled: false}
  vision: {latency_ms: 0.0}
settings:
  - name: 3 m, fast
    set: {}
  - name: 3 m, high's settings
    set: {render: {presets: {fast: {samples: 128, adaptive_threshold: 0.005, denoiser: openimagedenoise, pixel_filter: blackman_harris, pixel_filter_width_px: 1.5, max_bounces: 8, texture_interpolation: Smart}}}}
  - name: 5 m, fast
    set: {sim: {altitude_m: 5.0}}
  - name: 5 m, high's settings
    set: {sim: {altitude_m: 5.0}, render: {presets: {fast: {samples: 128, adaptive_threshold: 0.005, denoiser: openimagedenoise, pixel_filter: blackman_harris, pixel_filter_width_px: 1.5, max_bounces: 8, texture_interpolation: Smart}}}}
  # what might bring fast within the rule (docs/results/2026-12-25-elements-paper.md)
  - name: 3 m, fast, Blackman-Harris 1.5 px
    set: {render: {presets: {fast: {pixel_filter: blackman_harris, pixel_filter_width_px: 1.5}}}}
  - name: 3 m, fast, 8 samples
    set: {render: {presets: {fast: {samples: 8}}}}
  - name: 3 m, fast, OIDN high
    set: {render: {presets: {fast: {denoiser_prefilter: accurate, denoiser_quality: high}}}}
  - name: 3 m, fast, 4 samples, no denoiser
    set: {render: {presets: {fast: {denoiser: none}}}}
  - name: 5 m, fast, Blackman-Harris 1.5 px
    set: {render: {presets: {fast: {pixel_filter: blackman_harris, pixel_filter_width_px: 1.5}}}, sim: {altitude_m: 5.0}}
  - name: 5 m, fast, 8 samples
    set: {render: {presets: {fast: {samples: 8}}}, sim: {altitude_m: 5.0}}
  - name: 5 m, fast, OIDN high
    set: {render: {presets: {fast: {denoiser_prefilter: accurate, denoiser_quality: high}}}, sim: {altitude_m: 5.0}}
  - name: 5 m, fast, 4 samples, no denoiser
    set: {render: {presets: {fast: {denoiser: none}}}, sim: {altitude_m: 5.0}}
