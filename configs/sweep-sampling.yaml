# Sampling pattern and sample count at 1920 x 1080: Cycles' tabulated Sobol against its
# blue-noise pattern (error spread to high spatial frequencies, which the corner refiner's
# low-pass removes), on the 11 hover frames of configs/sweep-render.yaml.
# make sweep CONFIG=configs/sweep-sampling.yaml (≈ 10 min on 2 cores).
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
  - name: sobol 8 samples (paper)
    set: {}
  - name: sobol 4 samples
    set: {render: {presets: {paper: {samples: 4}}}}
  - name: sobol 2 samples
    set: {render: {presets: {paper: {samples: 2}}}}
  - name: blue noise 8 samples
    set: {render: {presets: {paper: {sampling_pattern: blue_noise}}}}
  - name: blue noise 4 samples
    set: {render: {presets: {paper: {sampling_pattern: blue_noise, samples: 4}}}}
  - name: blue noise 2 samples
    set: {render: {presets: {paper: {sampling_pattern: blue_noise, samples: 2}}}}
  - name: blue noise 2 samples, box 1 px
    set: {render: {presets: {paper: {sampling_pattern: blue_noise, samples: 2,
                                     pixel_filter: box, pixel_filter_width_px: 1.0}}}}
  - name: ideal reference
    renderer: ideal
    set: {}
