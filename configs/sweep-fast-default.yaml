# `fast`'s own treatment in the default profile's scene (physical sky, glossy print) at its
# 640 x 360: the cheapest setting within 10 % of `high`'s settings at that size? One sample of
# the board image (paper's drawing) carries the sky's and the gloss's noise there; the
# candidates add samples or OpenImageDenoise to it. The first 6 frames of the default hover, the
# render alone (no sensor model, no exposure time); then at 1.5 m and 5 m, and at 3 m as
# `make render` makes them (2 ms exposure, the sensor model).
# make sweep CONFIG=configs/sweep-fast-default.yaml (≈ 30-40 min on 2 cores).
sweep:
  trajectory: hover
  duration_s: 0.5             # 6 frames
  seeds: [0]
  preset: fast
  calibration: synthetic
base:
  board: {curl_m: 0.0, sag_m: 0.0, waviness_m: 0.0}   # measured on a flat print (before the sheet had a shape)
  render: {presets: {fast: {supersample: 1, samples: 16, adaptive_threshold: 0.05, denoiser: none, texture_interpolation: Linear, board_texels_per_square: 0, motion_blur: false, shutter_s: 0.0}}}  # the former fast where unset
  imaging: {enabled: false}
  vision: {latency_ms: 0.0}
settings:
  - name: fast (16 samples, adaptive 0.05, box 1 px, mesh board)
    set: {}
  - name: 16 samples, mesh board, OpenImageDenoise
    set: {render: {presets: {fast: {denoiser: openimagedenoise}}}}
  - name: 1 sample, board image 16 texels a square, Cubic
    set: {render: {presets: {fast: {samples: 1, adaptive_threshold: 0.0,
                                    board_texels_per_square: 16, texture_interpolation: Cubic}}}}
  - name: 1 sample, board image 16 texels, OpenImageDenoise
    set: {render: {presets: {fast: {samples: 1, adaptive_threshold: 0.0,
                                    board_texels_per_square: 16, texture_interpolation: Cubic,
                                    denoiser: openimagedenoise}}}}
  - name: 4 samples, board image 16 texels, OpenImageDenoise
    set: {render: {presets: {fast: {samples: 4, adaptive_threshold: 0.0,
                                    board_texels_per_square: 16, texture_interpolation: Cubic,
                                    denoiser: openimagedenoise}}}}
  - name: 16 samples, board image 16 texels
    set: {render: {presets: {fast: {samples: 16, adaptive_threshold: 0.0,
                                    board_texels_per_square: 16, texture_interpolation: Cubic}}}}
  - name: 16 samples, board image 16 texels, OpenImageDenoise
    set: {render: {presets: {fast: {samples: 16, adaptive_threshold: 0.0,
                                    board_texels_per_square: 16, texture_interpolation: Cubic,
                                    denoiser: openimagedenoise}}}}
  - name: 64 samples, board image 16 texels
    set: {render: {presets: {fast: {samples: 64, adaptive_threshold: 0.0,
                                    board_texels_per_square: 16, texture_interpolation: Cubic}}}}
  - name: high's settings at 640 x 360
    set: {render: {presets: {fast: {samples: 128, adaptive_threshold: 0.005,
                                    denoiser: openimagedenoise, pixel_filter: blackman_harris,
                                    pixel_filter_width_px: 1.5, max_bounces: 8,
                                    texture_interpolation: Smart}}}}
  - name: 1.5 m, fast
    set: {sim: {altitude_m: 1.5}}
  - name: 1.5 m, 1 sample, board image 16 texels, OpenImageDenoise
    set: {sim: {altitude_m: 1.5}, render: {presets: {fast: {samples: 1, adaptive_threshold: 0.0, board_texels_per_square: 16, texture_interpolation: Cubic, denoiser: openimagedenoise}}}}
  - name: 1.5 m, high's settings
    set: {sim: {altitude_m: 1.5}, render: {presets: {fast: {samples: 128, adaptive_threshold: 0.005, denoiser: openimagedenoise, pixel_filter: blackman_harris, pixel_filter_width_px: 1.5, max_bounces: 8, texture_interpolation: Smart}}}}
  - name: 5.0 m, fast
    set: {sim: {altitude_m: 5.0}}
  - name: 5.0 m, 1 sample, board image 16 texels, OpenImageDenoise
    set: {sim: {altitude_m: 5.0}, render: {presets: {fast: {samples: 1, adaptive_threshold: 0.0, board_texels_per_square: 16, texture_interpolation: Cubic, denoiser: openimagedenoise}}}}
  - name: 5.0 m, high's settings
    set: {sim: {altitude_m: 5.0}, render: {presets: {fast: {samples: 128, adaptive_threshold: 0.005, denoiser: openimagedenoise, pixel_filter: blackman_harris, pixel_filter_width_px: 1.5, max_bounces: 8, texture_interpolation: Smart}}}}
  - name: as make render draws them, fast
    set: {render: {presets: {fast: {motion_blur: true, shutter_s: 0.002}}}, imaging: {enabled: true}}
  - name: as make render draws them, 1 sample, board image 16 texels, OpenImageDenoise
    set: {render: {presets: {fast: {motion_blur: true, shutter_s: 0.002, samples: 1, adaptive_threshold: 0.0, board_texels_per_square: 16, texture_interpolation: Cubic, denoiser: openimagedenoise}}}, imaging: {enabled: true}}
