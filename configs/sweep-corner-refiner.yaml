# The corner refiner under the vehicle's shadow (docs/vision.md "Corners"): cv2.cornerSubPix
# alone against the default edges refiner (cornerSubPix checked by each corner's crossing of
# its two edges), on the default hover at 3 m, `fast`, the sun at azimuth 200° (the shadow
# towards +x): off the board at 55° and 75°, on its edge at 80°, across it at 85°.
# make sweep CONFIG=configs/sweep-corner-refiner.yaml (≈ 10 min on 2 cores; the renders are
# shared by both refiners).
sweep:
  trajectory: hover
  duration_s: 3.0             # 31 frames at 10 Hz
  seeds: [0]
  preset: fast
  calibration: synthetic      # exact views through the same lens: the calibration is not the study
base:
  render: {presets: {fast: {samples: 4, supersample: 1, denoiser: openimagedenoise, denoiser_quality: balanced, denoiser_prefilter: fast}}}  # fast as it was measured here (2026-12-22 to 12-25)
  world: {sun_azimuth_deg: 200.0}
settings:
  - name: sun 55°, edges
    set: {world: {sun_elevation_deg: 55.0}}
  - name: sun 55°, subpix
    set: {world: {sun_elevation_deg: 55.0}, vision: {corner_refiner: subpix}}
  - name: sun 75°, edges
    set: {world: {sun_elevation_deg: 75.0}}
  - name: sun 75°, subpix
    set: {world: {sun_elevation_deg: 75.0}, vision: {corner_refiner: subpix}}
  - name: sun 80°, edges
    set: {world: {sun_elevation_deg: 80.0}}
  - name: sun 80°, subpix
    set: {world: {sun_elevation_deg: 80.0}, vision: {corner_refiner: subpix}}
  - name: sun 85°, edges
    set: {world: {sun_elevation_deg: 85.0}}
  - name: sun 85°, subpix
    set: {world: {sun_elevation_deg: 85.0}, vision: {corner_refiner: subpix}}
