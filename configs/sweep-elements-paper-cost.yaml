# What each of the world's elements costs a `paper` frame (results/2026-12-25-elements-paper.md):
# rows of configs/sweep-elements-paper.yaml and the ground's parts one at a time, 4 frames
# each (the render cost: the mean of the last 3), one after the other in one run.
# make sweep CONFIG=configs/sweep-elements-paper-cost.yaml (≈ 15 min on 2 cores).
sweep:
  trajectory: hover
  duration_s: 0.3             # 4 frames
  seeds: [0]
  preset: paper
  calibration: synthetic
base:
  world: {sun_azimuth_deg: 200.0}
settings:
  - name: the default world (every element on)
    set: {}
  - name: every element off (flat print, bare clean ground, the sensor without its look)
    set: {board: {curl_m: 0.0, sag_m: 0.0, waviness_m: 0.0}, imaging: {color_filter: rgb, dark_current_e_s: 0.0, dsnu_e: 0.0, hot_pixel_fraction: 0.0, olpf_px: 0.0, prnu_pct: 0.0, vignetting_cos4: false, vignetting_mechanical_depth: 0.0, white_balance: none}, world: {clutter_density_m2: 0.0, curb_distance_m: 0.0, ground_marking_offset_m: 0.0, ground_wear: 0.0}}
  - name: sun 85°, the shadow across the board
    set: {world: {sun_elevation_deg: 85.0}}
  - name: clouds 0.6
    set: {world: {cloud_cover: 0.6, cloud_scale_m: 1.5}}
  - name: flat print
    set: {board: {curl_m: 0.0, sag_m: 0.0, waviness_m: 0.0}}
  - name: no clutter, clean ground
    set: {world: {clutter_density_m2: 0.0, curb_distance_m: 0.0, ground_marking_offset_m: 0.0, ground_wear: 0.0}}
  - name: dense clutter (3 /m²)
    set: {world: {clutter_density_m2: 3.0}}
  - name: 4 on the board
    set: {world: {clutter_on_board: 4}}
  - name: 1/16 light, 8 ms
    set: {imaging: {electrons_per_radiance_s: 300000.0}, render: {presets: {paper: {shutter_s: 0.008}}}}
  - name: the default world, again
    set: {world: {sun_azimuth_deg: 200.0001}}
  - name: no clutter
    set: {world: {clutter_density_m2: 0.0}}
  - name: clean ground (wear 0)
    set: {world: {ground_wear: 0.0}}
  - name: no kerb, no line
    set: {world: {curb_distance_m: 0.0, ground_marking_offset_m: 0.0}}
