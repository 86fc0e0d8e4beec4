# OpenImageDenoise at `balanced` (fast prefilter) on 2 and 4 samples against today's `fast`
# (1 sample, `high` + `accurate`) and `high`'s settings at 640 x 360, at 1.5, 3 and 5 m, on the
# first 6 frames of the default hover in today's default world (docs/results/2026-12-22-fast-cost.md:
# the next candidates after 4 samples without a denoiser failed at 5 m).
# make sweep CONFIG=configs/sweep-fast-balanced.yaml (≈ 25 min on 2 cores, most of it `high`).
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
  - name: 1.5 m, fast (1 sample, OpenImageDenoise high)
    set: {sim: {altitude_m: 1.5}}
  - name: 1.5 m, 2 samples, balanced
    set: {sim: {altitude_m: 1.5}, render: {presets: {fast: {samples: 2, denoiser_quality: balanced, denoiser_prefilter: fast}}}}
  - name: 1.5 m, 4 samples, balanced
    set: {sim: {altitude_m: 1.5}, render: {presets: {fast: {samples: 4, denoiser_quality: balanced, denoiser_prefilter: fast}}}}
  - name: 1.5 m, high's settings
    set: {sim: {altitude_m: 1.5}, render: {presets: {fast: {samples: 128, adaptive_threshold: 0.005, denoiser: openimagedenoise, pixel_filter: blackman_harris, pixel_filter_width_px: 1.5, max_bounces: 8, texture_interpolation: Smart}}}}
  - name: 3 m, fast (1 sample, OpenImageDenoise high)
    set: {}
  - name: 3 m, 2 samples, balanced
    set: {render: {presets: {fast: {samples: 2, denoiser_quality: balanced, denoiser_prefilter: fast}}}}
  - name: 3 m, 4 samples, balanced
    set: {render: {presets: {fast: {samples: 4, denoiser_quality: balanced, denoiser_prefilter: fast}}}}
  - name: 3 m, high's settings
    set: {render: {presets: {fast: {samples: 128, adaptive_threshold: 0.005, denoiser: openimagedenoise, pixel_filter: blackman_harris, pixel_filter_width_px: 1.5, max_bounces: 8, texture_interpolation: Smart}}}}
  - name: 5 m, fast (1 sample, OpenImageDenoise high)
    set: {sim: {altitude_m: 5.0}}
  - name: 5 m, 2 samples, balanced
    set: {sim: {altitude_m: 5.0}, render: {presets: {fast: {samples: 2, denoiser_quality: balanced, denoiser_prefilter: fast}}}}
  - name: 5 m, 4 samples, balanced
    set: {sim: {altitude_m: 5.0}, render: {presets: {fast: {samples: 4, denoiser_quality: balanced, denoiser_prefilter: fast}}}}
  - name: 5 m, high's settings
    set: {sim: {altitude_m: 5.0}, render: {presets: {fast: {samples: 128, adaptive_threshold: 0.005, denoiser: openimagedenoise, pixel_filter: blackman_harris, pixel_filter_width_px: 1.5, max_bounces: 8, texture_interpolation: Smart}}}}
