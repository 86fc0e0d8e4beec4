# The world's elements at `paper` (1920 x 1080, one sample, the board an image of 64 texels a
# square): the rows of the `fast` element sweeps (sweep-shadow-clouds, sweep-curl,
# sweep-clutter, sweep-camera-look) on the default hover at 3 m, each element alone against
# the default world, and the world with all of them off. Detection rate, corner error against
# the true (curled) corners, PnP and ekf error, render cost. The develop-only rows (the
# camera's look, the light) are developed from the default world's linear frames; every other
# row renders its own. make sweep CONFIG=configs/sweep-elements-paper.yaml (≈ 40 min on
# 2 cores: 12 renders of 21 frames at about 5 s a frame).
sweep:
  trajectory: hover
  duration_s: 2.0             # 21 frames at 10 Hz
  seeds: [0]
  preset: paper
  calibration: synthetic      # exact views through the same lens: the calibration is not the study
base:
  world: {sun_azimuth_deg: 200.0}   # the vehicle's shadow towards +x (sweep-shadow-clouds)
settings:
  - name: the default world (every element on)
    set: {}
  - name: every element off (flat print, bare clean ground, the sensor without its look)
    set: {board: {curl_m: 0.0, sag_m: 0.0, waviness_m: 0.0},
          world: {clutter_density_m2: 0.0, curb_distance_m: 0.0, ground_wear: 0.0,
                  ground_marking_offset_m: 0.0},
          imaging: {color_filter: rgb, vignetting_cos4: false, white_balance: none,
                    vignetting_mechanical_depth: 0.0, prnu_pct: 0.0, dsnu_e: 0.0,
                    dark_current_e_s: 0.0, hot_pixel_fraction: 0.0, olpf_px: 0.0}}
  - name: sun 75°
    set: {world: {sun_elevation_deg: 75.0}}
  - name: sun 80°, the shadow on the board's edge
    set: {world: {sun_elevation_deg: 80.0}}
  - name: sun 85°, the shadow across the board
    set: {world: {sun_elevation_deg: 85.0}}
  - name: clouds 0.3
    set: {world: {cloud_cover: 0.3, cloud_scale_m: 1.5}}
  - name: clouds 0.6
    set: {world: {cloud_cover: 0.6, cloud_scale_m: 1.5}}
  - name: flat print
    set: {board: {curl_m: 0.0, sag_m: 0.0, waviness_m: 0.0}}
  - name: curl 10 mm
    set: {board: {curl_m: 0.01}}
  - name: no clutter, clean ground
    set: {world: {clutter_density_m2: 0.0, curb_distance_m: 0.0, ground_wear: 0.0,
                  ground_marking_offset_m: 0.0}}
  - name: dense clutter (3 /m²)
    set: {world: {clutter_density_m2: 3.0}}
  - name: 4 on the board
    set: {world: {clutter_on_board: 4}}
  - name: the sensor without its look
    set: {imaging: {color_filter: rgb, vignetting_cos4: false, white_balance: none,
                    vignetting_mechanical_depth: 0.0, prnu_pct: 0.0, dsnu_e: 0.0,
                    dark_current_e_s: 0.0, hot_pixel_fraction: 0.0, olpf_px: 0.0}}
  - name: mono sensor, a third of the light
    set: {imaging: {color_filter: mono, electrons_per_radiance_s: 1.6e+6}}
  - name: 1/16 light, 2 ms
    set: {imaging: {electrons_per_radiance_s: 3.0e+5}}
  - name: 1/16 light, 8 ms
    set: {imaging: {electrons_per_radiance_s: 3.0e+5},
          render: {presets: {paper: {shutter_s: 0.008}}}}
