# How `paper` draws a frame in one sample (docs/rendering.md "Choosing the presets"): Cycles'
# single sample goes through each pixel's centre, so the board's edges are antialiased only by
# the texture filter of the board drawn as an image, as in a game engine. Texel density, filter
# and sky around 1 sample, against `paper` as it was until 2026-12-18 (8 samples, the mesh
# board) and the ideal image: 11 frames of the default hover at 1920 x 1080, the render alone
# (no exposure time, Blender's encoding). make sweep CONFIG=configs/sweep-paper-drawing.yaml
# (≈ 15 min on 2 cores).
sweep:
  trajectory: hover
  duration_s: 1.0             # 11 frames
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
  - name: mesh board, 1 sample
    set: {render: {presets: {paper: {board_texels_per_square: 0}}}}
  - name: image 81, Linear, physical sky
    set: {render: {presets: {paper: {board_texels_per_square: 81, texture_interpolation: Linear}}}}
  - name: image 81, Linear, uniform sky
    set: {world: {sky_model: uniform},
          render: {presets: {paper: {board_texels_per_square: 81, texture_interpolation: Linear}}}}
  - name: image 81, Linear, uniform sky, 2 samples
    set: {world: {sky_model: uniform},
          render: {presets: {paper: {board_texels_per_square: 81, texture_interpolation: Linear,
                                     samples: 2}}}}
  - name: image 48, Linear, uniform sky
    set: {world: {sky_model: uniform},
          render: {presets: {paper: {board_texels_per_square: 48, texture_interpolation: Linear}}}}
  - name: image 32, Cubic, uniform sky
    set: {world: {sky_model: uniform}, render: {presets: {paper: {board_texels_per_square: 32}}}}
  - name: image 48, Cubic, uniform sky
    set: {world: {sky_model: uniform}, render: {presets: {paper: {board_texels_per_square: 48}}}}
  - name: image 64, Cubic, uniform sky (paper, configs/paper.yaml)
    set: {world: {sky_model: uniform}}
  - name: image 81, Cubic, uniform sky
    set: {world: {sky_model: uniform}, render: {presets: {paper: {board_texels_per_square: 81}}}}
  - name: image 128, Cubic, uniform sky
    set: {world: {sky_model: uniform}, render: {presets: {paper: {board_texels_per_square: 128}}}}
  - name: image 64, Cubic, physical sky (paper, configs/default.yaml)
    set: {}
  - name: image 81, Cubic, physical sky
    set: {render: {presets: {paper: {board_texels_per_square: 81}}}}
  - name: paper until 2026-12-18, 2 ms exposure
    set: {render: {presets: {paper: {samples: 8, texture_interpolation: Smart,
                                     board_texels_per_square: 0, motion_blur: true,
                                     shutter_s: 0.002}}}}
  - name: image 64, Cubic, physical sky, 2 ms exposure (paper, configs/default.yaml)
    set: {render: {presets: {paper: {motion_blur: true, shutter_s: 0.002}}}}
  - name: ideal reference (box 1 px)
    renderer: ideal
    set: {}
