# `paper` against `high` in the paper profile's own scene (configs/paper.yaml): the uniform sky
# and a Lambertian board print (specular level 0, as the paper's game engine drew it), the
# first 6 frames of the default hover at 1920 x 1080, the render alone (no exposure time,
# Blender's encoding), every row in the same run. The glossy print of configs/default.yaml
# (specular level 0.25) is one row, for the noise its gloss leaves in one sample.
# make sweep CONFIG=configs/sweep-paper-lambertian.yaml (≈ 30-40 min on 2 cores: high's frames)
sweep:
  trajectory: hover
  duration_s: 0.5             # 6 frames
  seeds: [0]
  preset: paper
  calibration: synthetic
base:
  world: {sky_model: uniform}
  board: {specular_level: 0.0, curl_m: 0.0, sag_m: 0.0, waviness_m: 0.0}
  render: {presets: {paper: {motion_blur: false, shutter_s: 0.0}}}
  imaging: {enabled: false}
  vision: {latency_ms: 0.0}
settings:
  - name: paper (1 sample, board image 64 Cubic), Lambertian print
    set: {}
  - name: paper, the glossy print (specular level 0.25)
    set: {board: {specular_level: 0.25}}
  - name: high (128 samples, adaptive 0.005, OpenImageDenoise, Blackman-Harris 1.5 px, 8 bounces)
    set: {render: {presets: {paper: {samples: 128, adaptive_threshold: 0.005,
                                     denoiser: openimagedenoise, pixel_filter: blackman_harris,
                                     pixel_filter_width_px: 1.5, max_bounces: 8,
                                     texture_interpolation: Smart, board_texels_per_square: 0}}}}
  - name: ideal reference (Blackman-Harris 1.5 px)
    renderer: ideal
    set: {render: {presets: {paper: {pixel_filter: blackman_harris, pixel_filter_width_px: 1.5}}}}
