# The `fast` preset's treatment (640 x 360): samples and pixel filter against the `high`
# preset's settings at the same resolution, on the 11 hover frames of configs/sweep-render.yaml.
# make sweep CONFIG=configs/sweep-fast.yaml (≈ 10 min on 2 cores).
sweep:
  trajectory: hover
  duration_s: 1.0             # 11 frames
  seeds: [0]
  preset: fast
  calibration: synthetic
base:
  board: {curl_m: 0.0, sag_m: 0.0, waviness_m: 0.0}   # measured on a flat print (before the sheet had a shape)
  # no blur: the render alone; the filter `fast` had before 2026-12-17 (this sweep's rows)
  # and the 8 samples it had until 2026-12-18
  render: {presets: {fast: {supersample: 1, adaptive_threshold: 0.05, denoiser: none, texture_interpolation: Linear, board_texels_per_square: 0, samples: 8, motion_blur: false, shutter_s: 0.0,  # the former fast where unset
                            pixel_filter: blackman_harris,
                            pixel_filter_width_px: 1.5}}}
  imaging: {enabled: false}   # Blender's encoding: what the path tracer leaves
  vision: {latency_ms: 0.0}
settings:
  - name: fast as of 2026-12-15 (8 samples, adaptive 0.05, Blackman-Harris 1.5 px)
    set: {}
  - name: 8 samples, box 1 px
    set: {render: {presets: {fast: {pixel_filter: box, pixel_filter_width_px: 1.0}}}}
  - name: 16 samples, box 1 px
    set: {render: {presets: {fast: {samples: 16, pixel_filter: box, pixel_filter_width_px: 1.0}}}}
  - name: 32 samples, box 1 px
    set: {render: {presets: {fast: {samples: 32, pixel_filter: box, pixel_filter_width_px: 1.0}}}}
  - name: 64 samples, box 1 px
    set: {render: {presets: {fast: {samples: 64, pixel_filter: box, pixel_filter_width_px: 1.0}}}}
  - name: 4 samples, box 1 px
    set: {render: {presets: {fast: {samples: 4, pixel_filter: box, pixel_filter_width_px: 1.0}}}}
  - name: 16 samples, adaptive off, Blackman-Harris 1.5 px
    set: {render: {presets: {fast: {samples: 16, adaptive_threshold: 0.0}}}}
  - name: high's settings at 640 x 360 (128 samples, adaptive 0.005, OpenImageDenoise)
    set: {render: {presets: {fast: {samples: 128, adaptive_threshold: 0.005,
                                    denoiser: openimagedenoise, max_bounces: 8}}}}
  - name: ideal reference
    renderer: ideal
    set: {}
