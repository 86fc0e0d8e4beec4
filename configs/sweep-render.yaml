# Render settings around the paper preset (the sweep issue's first axes): 11 frames of the
# default hover at 1920 x 1080, one setting changed per row, the ideal reference image beside.
# make sweep CONFIG=configs/sweep-render.yaml (≈ 10-15 min on 2 cores).
sweep:
  trajectory: hover
  duration_s: 1.0             # 11 frames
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
  - name: paper (8 samples, 4 bounces)
    set: {}
  - name: 16 samples
    set: {render: {presets: {paper: {samples: 16}}}}
  - name: 4 samples
    set: {render: {presets: {paper: {samples: 4}}}}
  - name: 2 samples
    set: {render: {presets: {paper: {samples: 2}}}}
  - name: 2 samples + OpenImageDenoise
    set: {render: {presets: {paper: {samples: 2, denoiser: openimagedenoise}}}}
  - name: 2 bounces
    set: {render: {presets: {paper: {max_bounces: 2}}}}
  - name: 1 bounce
    set: {render: {presets: {paper: {max_bounces: 1}}}}
  - name: box filter 1 px
    set: {render: {presets: {paper: {pixel_filter: box, pixel_filter_width_px: 1.0}}}}
  - name: ideal reference
    renderer: ideal
    set: {}
