# `fast`'s denoiser in today's default world (docs/results/2026-12-22-fast-cost.md: four fifths
# of a `fast` frame is OpenImageDenoise at `high`, and it paints worms on moving frames): its
# quality and prefilter, none, and `high`'s settings as the reference, on the first 6 frames of
# the default hover at 3 m, the render alone (no sensor model, no exposure time).
# make sweep CONFIG=configs/sweep-fast-denoiser.yaml (≈ 15 min on 2 cores).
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
  - name: fast (1 sample, OpenImageDenoise high, accurate prefilter)
    set: {}
  - name: 1 sample, OpenImageDenoise balanced, fast prefilter
    set: {render: {presets: {fast: {denoiser_quality: balanced, denoiser_prefilter: fast}}}}
  - name: 1 sample, OpenImageDenoise fast, fast prefilter
    set: {render: {presets: {fast: {denoiser_quality: fast, denoiser_prefilter: fast}}}}
  - name: 1 sample, no denoiser
    set: {render: {presets: {fast: {denoiser: none}}}}
  - name: 4 samples, no denoiser
    set: {render: {presets: {fast: {samples: 4, denoiser: none}}}}
  - name: high's settings at 640 x 360
    set: {render: {presets: {fast: {samples: 128, adaptive_threshold: 0.005,
                                    denoiser: openimagedenoise, pixel_filter: blackman_harris,
                                    pixel_filter_width_px: 1.5, max_bounces: 8,
                                    texture_interpolation: Smart}}}}
