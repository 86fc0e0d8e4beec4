# One sample of the board image against the distance, which sets a texel's size in pixels
# (Cycles has no mipmaps): hovers at 1.5 m and 5 m (the random starts' near and far end with
# the inner corners in view) at fast's 640 x 360, against fast and high's settings there, and
# paper's 1080p drawing at 5 m at 32 and 64 texels a square against the ideal image; the paper
# profile's scene (uniform sky, Lambertian print), the first 3 frames, the render alone.
# make sweep CONFIG=configs/sweep-fast-distance.yaml (≈ 10 min on 2 cores)
sweep:
  trajectory: hover
  duration_s: 0.2             # 3 frames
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
  - name: 1.5 m, fast
    set: {sim: {altitude_m: 1.5}}
  - name: 1.5 m, 1 sample, image 16 texels a square
    set: {sim: {altitude_m: 1.5}, render: {presets: {fast: {samples: 1, adaptive_threshold: 0.0, board_texels_per_square: 16, texture_interpolation: Cubic}}}}
  - name: 1.5 m, 1 sample, image 32 texels a square
    set: {sim: {altitude_m: 1.5}, render: {presets: {fast: {samples: 1, adaptive_threshold: 0.0, board_texels_per_square: 32, texture_interpolation: Cubic}}}}
  - name: 1.5 m, high's settings
    set: {sim: {altitude_m: 1.5}, render: {presets: {fast: {samples: 128, adaptive_threshold: 0.005, denoiser: openimagedenoise, pixel_filter: blackman_harris, pixel_filter_width_px: 1.5, max_bounces: 8, texture_interpolation: Smart}}}}
  - name: 1.5 m, ideal reference
    renderer: ideal
    set: {sim: {altitude_m: 1.5}, render: {presets: {fast: {pixel_filter: blackman_harris, pixel_filter_width_px: 1.5}}}}
  - name: 5.0 m, fast
    set: {sim: {altitude_m: 5.0}}
  - name: 5.0 m, 1 sample, image 16 texels a square
    set: {sim: {altitude_m: 5.0}, render: {presets: {fast: {samples: 1, adaptive_threshold: 0.0, board_texels_per_square: 16, texture_interpolation: Cubic}}}}
  - name: 5.0 m, 1 sample, image 32 texels a square
    set: {sim: {altitude_m: 5.0}, render: {presets: {fast: {samples: 1, adaptive_threshold: 0.0, board_texels_per_square: 32, texture_interpolation: Cubic}}}}
  - name: 5.0 m, high's settings
    set: {sim: {altitude_m: 5.0}, render: {presets: {fast: {samples: 128, adaptive_threshold: 0.005, denoiser: openimagedenoise, pixel_filter: blackman_harris, pixel_filter_width_px: 1.5, max_bounces: 8, texture_interpolation: Smart}}}}
  - name: 5.0 m, ideal reference
    renderer: ideal
    set: {sim: {altitude_m: 5.0}, render: {presets: {fast: {pixel_filter: blackman_harris, pixel_filter_width_px: 1.5}}}}
  - name: 1080p, 5.0 m, paper's drawing at 32 texels a square
    set: {sim: {altitude_m: 5.0}, render: {presets: {fast: {width_px: 1920, height_px: 1080, samples: 1, adaptive_threshold: 0.0, board_texels_per_square: 32, texture_interpolation: Cubic, max_bounces: 4}}}}
  - name: 1080p, 5.0 m, paper's drawing at 64 texels a square
    set: {sim: {altitude_m: 5.0}, render: {presets: {fast: {width_px: 1920, height_px: 1080, samples: 1, adaptive_threshold: 0.0, board_texels_per_square: 64, texture_interpolation: Cubic, max_bounces: 4}}}}
  - name: 1080p, 5.0 m, ideal reference
    renderer: ideal
    set: {sim: {altitude_m: 5.0}, render: {presets: {fast: {width_px: 1920, height_px: 1080, pixel_filter: blackman_harris, pixel_filter_width_px: 1.5}}}}
