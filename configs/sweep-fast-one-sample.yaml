# `paper`'s way of drawing (one sample, the board an image under Cubic filtering) at `fast`'s
# 640 x 360 (squares ≈ 27 px), against `fast` (16 samples of the mesh board) and `high`'s
# settings at that size, in the paper profile's scene (uniform sky, Lambertian print) and in
# the default one (physical sky, glossy print): the first 6 frames of the default hover, the
# render alone. make sweep CONFIG=configs/sweep-fast-one-sample.yaml (≈ 10-15 min on 2 cores).
sweep:
  trajectory: hover
  duration_s: 0.5             # 6 frames
  seeds: [0]
  preset: fast
  calibration: synthetic
base:
  world: {sky_model: uniform}
  board: {specular_level: 0.0, curl_m: 0.0, sag_m: 0.0, waviness_m: 0.0}
  render: {presets: {fast: {supersample: 1, samples: 16, adaptive_threshold: 0.05, denoiser: none, texture_interpolation: Linear, board_texels_per_square: 0, motion_blur: false, shutter_s: 0.0}}}  # the former fast where unset
  imaging: {enabled: false}
  vision: {latency_ms: 0.0}
settings:
  - name: fast (16 samples, adaptive 0.05, box 1 px, mesh board)
    set: {}
  - name: 1 sample, board image 8 texels a square, Cubic
    set: {render: {presets: {fast: {samples: 1, adaptive_threshold: 0.0,
                                    board_texels_per_square: 8, texture_interpolation: Cubic}}}}
  - name: 1 sample, board image 16 texels a square, Cubic
    set: {render: {presets: {fast: {samples: 1, adaptive_threshold: 0.0,
                                    board_texels_per_square: 16, texture_interpolation: Cubic}}}}
  - name: 1 sample, board image 32 texels a square, Cubic
    set: {render: {presets: {fast: {samples: 1, adaptive_threshold: 0.0,
                                    board_texels_per_square: 32, texture_interpolation: Cubic}}}}
  - name: 1 sample, board image 64 texels a square, Cubic
    set: {render: {presets: {fast: {samples: 1, adaptive_threshold: 0.0,
                                    board_texels_per_square: 64, texture_interpolation: Cubic}}}}
  - name: high's settings at 640 x 360
    set: {render: {presets: {fast: {samples: 128, adaptive_threshold: 0.005,
                                    denoiser: openimagedenoise, pixel_filter: blackman_harris,
                                    pixel_filter_width_px: 1.5, max_bounces: 8,
                                    texture_interpolation: Smart}}}}
  - name: ideal reference (Blackman-Harris 1.5 px)
    renderer: ideal
    set: {render: {presets: {fast: {pixel_filter: blackman_harris, pixel_filter_width_px: 1.5}}}}
  - name: default scene, fast
    set: {world: {sky_model: physical}, board: {specular_level: 0.25}}
  - name: default scene, 1 sample, board image 16 texels a square, Cubic
    set: {world: {sky_model: physical}, board: {specular_level: 0.25},
          render: {presets: {fast: {samples: 1, adaptive_threshold: 0.0,
                                    board_texels_per_square: 16, texture_interpolation: Cubic}}}}
  - name: default scene, high's settings at 640 x 360
    set: {world: {sky_model: physical}, board: {specular_level: 0.25},
          render: {presets: {fast: {samples: 128, adaptive_threshold: 0.005,
                                    denoiser: openimagedenoise, pixel_filter: blackman_harris,
                                    pixel_filter_width_px: 1.5, max_bounces: 8,
                                    texture_interpolation: Smart}}}}
