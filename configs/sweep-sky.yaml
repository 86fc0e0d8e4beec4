# The sky's noise at 1920 x 1080: Blender's physical sky against a uniform sky of the same
# irradiance (docs/rendering.md "Sky"), samples and pixel filter, on the 11 hover frames of
# configs/sweep-render.yaml. make sweep CONFIG=configs/sweep-sky.yaml (≈ 12 min on 2 cores).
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
  - name: physical sky, 8 samples (paper)
    set: {}
  - name: uniform sky, 8 samples
    set: {world: {sky_model: uniform}}
  - name: uniform sky, 4 samples
    set: {world: {sky_model: uniform}, render: {presets: {paper: {samples: 4}}}}
  - name: uniform sky, 2 samples
    set: {world: {sky_model: uniform}, render: {presets: {paper: {samples: 2}}}}
  - name: uniform sky, 1 sample
    set: {world: {sky_model: uniform}, render: {presets: {paper: {samples: 1}}}}
  - name: uniform sky, 4 samples, box 1 px
    set: {world: {sky_model: uniform},
          render: {presets: {paper: {samples: 4, pixel_filter: box, pixel_filter_width_px: 1.0}}}}
  - name: uniform sky, 2 samples, box 1 px
    set: {world: {sky_model: uniform},
          render: {presets: {paper: {samples: 2, pixel_filter: box, pixel_filter_width_px: 1.0}}}}
  - name: uniform sky, 2 samples, blue noise
    set: {world: {sky_model: uniform},
          render: {presets: {paper: {samples: 2, sampling_pattern: blue_noise}}}}
  - name: ideal reference
    renderer: ideal
    set: {}
