# The cost of the adopted `paper` against Blender's factory Cycles settings (4096 samples,
# adaptive threshold 0.01, OpenImageDenoise, Blackman-Harris 1.5 px, 12 bounces, AgX, blue
# noise) on the same frames, in the same run: the first 2 frames of the default hover at
# 1920 x 1080 (a sweep's render time is the mean after a render's first frame: here the
# second). make sweep CONFIG=configs/sweep-paper-cost.yaml (≈ 10-15 min on 2 cores).
sweep:
  trajectory: hover
  duration_s: 0.1             # 2 frames
  seeds: [0]
  preset: paper
  calibration: synthetic
base:
  board: {curl_m: 0.0, sag_m: 0.0, waviness_m: 0.0}   # measured on a flat print (before the sheet had a shape)
  render: {presets: {paper: {motion_blur: false, shutter_s: 0.0}}}
  imaging: {enabled: false}
  vision: {latency_ms: 0.0}
settings:
  - name: Blender's factory Cycles settings
    set: {render: {presets: {paper: {samples: 4096, adaptive_threshold: 0.01,
                                     denoiser: openimagedenoise, pixel_filter: blackman_harris,
                                     pixel_filter_width_px: 1.5, max_bounces: 12,
                                     view_transform: AgX, sampling_pattern: blue_noise,
                                     texture_interpolation: Smart, board_texels_per_square: 0}}}}
  - name: paper until 2026-12-18 (8 samples, box 1 px, mesh board)
    set: {render: {presets: {paper: {samples: 8, texture_interpolation: Smart,
                                     board_texels_per_square: 0}}}}
  - name: paper (1 sample, board image 64 Cubic), physical sky
    set: {}
  - name: paper (1 sample, board image 64 Cubic), uniform sky
    set: {world: {sky_model: uniform}}
