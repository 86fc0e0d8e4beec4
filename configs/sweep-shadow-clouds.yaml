# Light across the board (docs/rendering.md "The vehicle and its shadow", "Clouds"): the
# vehicle's shadow as the sun climbs (its centre 3 m / tan(elevation) from the nadir, towards
# +x at azimuth 200°: on the board's edge at 80°, across it at 85°) and drifting cloud shadows
# (1.5 m features, 5.4 m/s) on the default hover at 3 m, `fast`, the default camera and print.
# make sweep CONFIG=configs/sweep-shadow-clouds.yaml (≈ 10 min on 2 cores).
sweep:
  trajectory: hover
  duration_s: 3.0             # 31 frames at 10 Hz
  seeds: [0]
  preset: fast
  calibration: synthetic      # exact views through the same lens: the calibration is not the study
base:
  render: {presets: {fast: {samples: 1, supersample: 1, denoiser: openimagedenoise, denoiser_quality: high, denoiser_prefilter: accurate}}}  # fast as it was measured here (2026-12-18 to 12-22)
  world: {sun_azimuth_deg: 200.0}
settings:
  - name: sun 55°, no shadow in view
    set: {world: {sun_elevation_deg: 55.0}}
  - name: sun 70°
    set: {world: {sun_elevation_deg: 70.0}}
  - name: sun 75°
    set: {world: {sun_elevation_deg: 75.0}}
  - name: sun 80°, the shadow on the board's edge
    set: {world: {sun_elevation_deg: 80.0}}
  - name: sun 85°, the shadow across the board
    set: {world: {sun_elevation_deg: 85.0}}
  - name: sun 55°, clouds 0.3
    set: {world: {sun_elevation_deg: 55.0, cloud_cover: 0.3, cloud_scale_m: 1.5}}
  - name: sun 55°, clouds 0.6
    set: {world: {sun_elevation_deg: 55.0, cloud_cover: 0.6, cloud_scale_m: 1.5}}
