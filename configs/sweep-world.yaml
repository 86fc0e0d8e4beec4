# The world and the print around the `fast` preset: sun elevation, sky strength, ground texture,
# board contrast, and the board drawn as an image at a few texel densities and texture filters
# (the paper's remark that weak texture filtering made its board look foggy). The default
# realistic profile (wind, exposure blur, the image sensor), 21 hover frames at 640 x 360
# (27 px squares). make sweep CONFIG=configs/sweep-world.yaml (≈ 20 min on 2 cores).
sweep:
  trajectory: hover
  duration_s: 2.0             # 21 frames
  seeds: [0]
  preset: fast
  calibration: synthetic
base:                         # `fast` as it was until 2026-12-18 (8 samples)
  board: {curl_m: 0.0, sag_m: 0.0, waviness_m: 0.0}   # measured on a flat print (before the sheet had a shape)
  render: {presets: {fast: {supersample: 1, adaptive_threshold: 0.05, denoiser: none, texture_interpolation: Linear, board_texels_per_square: 0, samples: 8}}}  # the former fast where unset
settings:
  - name: "default world (sun 55°, sky 0.03, asphalt, print 0.03/0.8)"
    set: {}
  - name: sun elevation 20°
    set: {world: {sun_elevation_deg: 20.0}}
  - name: sun elevation 35°
    set: {world: {sun_elevation_deg: 35.0}}
  - name: sun elevation 80°
    set: {world: {sun_elevation_deg: 80.0}}
  - name: sky strength 0.01
    set: {world: {sky_strength: 0.01}}
  - name: sky strength 0.1
    set: {world: {sky_strength: 0.1}}
  - name: overcast (no sun, sky 0.1)
    set: {world: {sun_strength_W_m2: 0.0, sky_strength: 0.1}}
  - name: concrete ground
    set: {world: {ground_texture: concrete}}
  - name: grass ground
    set: {world: {ground_texture: grass}}
  - name: faded print (black 0.15)
    set: {board: {black_albedo: 0.15}}
  - name: low-contrast print (black 0.3, white 0.6)
    set: {board: {black_albedo: 0.3, white_albedo: 0.6}}
  - name: board image, 128 texels a square, Linear
    set: {render: {presets: {fast: {board_texels_per_square: 128}}}}
  - name: board image, 8 texels a square, Linear
    set: {render: {presets: {fast: {board_texels_per_square: 8}}}}
  - name: board image, 4 texels a square, Linear
    set: {render: {presets: {fast: {board_texels_per_square: 4}}}}
  - name: board image, 4 texels a square, Cubic
    set: {render: {presets: {fast: {board_texels_per_square: 4, texture_interpolation: Cubic}}}}
  - name: board image, 4 texels a square, Closest
    set: {render: {presets: {fast: {board_texels_per_square: 4, texture_interpolation: Closest}}}}
  - name: board image, 2 texels a square, Linear
    set: {render: {presets: {fast: {board_texels_per_square: 2}}}}
  - name: ideal reference
    renderer: ideal
    set: {}
