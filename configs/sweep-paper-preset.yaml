# The adopted `paper` against the `high` reference on the same frames, in the same run: the
# first 6 frames of the default hover at 1920 x 1080, the render alone (no exposure time,
# Blender's encoding). high costs minutes a frame. make sweep CONFIG=configs/sweep-paper-preset.yaml
# (≈ 20-40 min on 2 cores).
sweep:
  trajectory: hover
  duration_s: 0.5             # 6 frames
  seeds: [0]
  preset: paper
  calibration: synthetic
base:
  board: {curl_m: 0.0, sag_m: 0.0, waviness_m: 0.0}   # measured on a flat print (before the sheet had a shape)
  render: {presets: {paper: {motion_blur: false, shutter_s: 0.0}}}
  imaging: {enabled: false}
  vision: {latency_ms: 0.0}
settings:
  - name: paper until 2026-12-18 (8 samples, box 1 px, mesh board)
    set: {render: {presets: {paper: {samples: 8, texture_interpolation: Smart,
                                     board_texels_per_square: 0}}}}
  - name: paper (1 sample, board image 64 Cubic), physical sky
    set: {}
  - name: paper (1 sample, board image 64 Cubic), uniform sky
    set: {world: {sky_model: uniform}}
  - name: paper + OpenImageDenoise, uniform sky
    set: {world: {sky_model: uniform}, render: {presets: {paper: {denoiser: openimagedenoise}}}}
  - name: paper + OpenImageDenoise, physical sky
    set: {render: {presets: {paper: {denoiser: openimagedenoise}}}}
  - name: paper + OpenImageDenoise (no prefilter, fast), uniform sky
    set: {world: {sky_model: uniform},
          render: {presets: {paper: {denoiser: openimagedenoise, denoiser_prefilter: none,
                                     denoiser_quality: fast}}}}
  - name: paper + OpenImageDenoise (no prefilter, balanced), uniform sky
    set: {world: {sky_model: uniform},
          render: {presets: {paper: {denoiser: openimagedenoise, denoiser_prefilter: none,
                                     denoiser_quality: balanced}}}}
  - name: high (128 samples, adaptive 0.005, OpenImageDenoise, Blackman-Harris 1.5 px, 8 bounces)
    set: {render: {presets: {paper: {samples: 128, adaptive_threshold: 0.005,
                                     denoiser: openimagedenoise, pixel_filter: blackman_harris,
                                     pixel_filter_width_px: 1.5, max_bounces: 8,
                                     texture_interpolation: Smart, board_texels_per_square: 0}}}}
  - name: ideal reference (Blackman-Harris 1.5 px)
    renderer: ideal
    set: {render: {presets: {paper: {pixel_filter: blackman_harris, pixel_filter_width_px: 1.5}}}}
