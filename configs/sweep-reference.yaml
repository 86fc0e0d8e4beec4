# The `high` preset's settings (as a `paper` setting: a sweep renders one preset) against the `paper` candidates on the same frames, in the same run:
# the first 3 frames of the hover of configs/sweep-render.yaml at 1920 x 1080 (high costs
# minutes a frame). make sweep CONFIG=configs/sweep-reference.yaml (≈ 25 min on 2 cores).
sweep:
  trajectory: hover
  duration_s: 0.2             # 3 frames
  seeds: [0]
  preset: paper
  calibration: synthetic
base:
  board: {curl_m: 0.0, sag_m: 0.0, waviness_m: 0.0}   # measured on a flat print (before the sheet had a shape)
  # no blur: the render alone; the filter `paper` had before 2026-12-17 (this sweep's rows)
  # and `paper` as it was until 2026-12-18 (the mesh board, 8 samples)
  render: {presets: {paper: {motion_blur: false, shutter_s: 0.0, pixel_filter: blackman_harris,
                            pixel_filter_width_px: 1.5, samples: 8, texture_interpolation: Smart,
                            board_texels_per_square: 0}}}
  imaging: {enabled: false}   # Blender's encoding: what the path tracer leaves
  vision: {latency_ms: 0.0}
settings:
  - name: paper as of 2026-12-15 (8 samples, Blackman-Harris 1.5 px)
    set: {}
  - name: 8 samples, box 1 px
    set: {render: {presets: {paper: {pixel_filter: box, pixel_filter_width_px: 1.0}}}}
  - name: 16 samples, box 1 px
    set: {render: {presets: {paper: {samples: 16, pixel_filter: box, pixel_filter_width_px: 1.0}}}}
  - name: 32 samples, box 1 px
    set: {render: {presets: {paper: {samples: 32, pixel_filter: box, pixel_filter_width_px: 1.0}}}}
  - name: high (128 samples, adaptive 0.005, OpenImageDenoise, 8 bounces)
    set: {render: {presets: {paper: {samples: 128, adaptive_threshold: 0.005,
                                     denoiser: openimagedenoise, max_bounces: 8}}}}
  - name: ideal reference
    renderer: ideal
    set: {}
