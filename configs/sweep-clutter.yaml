# The ground and what lies on it (docs/rendering.md "Ground and clutter"): a bare world against
# the default clutter (0.8 objects a square metre off the print, a kerb, a worn asphalt with a
# painted line), dense clutter, leaves and twigs on the printed squares (occluders), and each
# of the five grounds with the default clutter, on the default hover at 3 m, `fast`, the
# default camera and print. make sweep CONFIG=configs/sweep-clutter.yaml (≈ 20 min on 2 cores).
sweep:
  trajectory: hover
  duration_s: 2.0             # 21 frames at 10 Hz
  seeds: [0]
  preset: fast
  calibration: synthetic      # exact views through the same lens: the calibration is not the study
base:
  render: {presets: {fast: {samples: 1, supersample: 1, denoiser: openimagedenoise, denoiser_quality: high, denoiser_prefilter: accurate}}}  # fast as it was measured here (2026-12-18 to 12-22)
settings:
  - name: bare (no clutter, clean asphalt)
    set: {world: {clutter_density_m2: 0.0, curb_distance_m: 0.0, ground_wear: 0.0,
                  ground_marking_offset_m: 0.0}}
  - name: default clutter (0.8 /m²)
    set: {}
  - name: dense clutter (3 /m²)
    set: {world: {clutter_density_m2: 3.0}}
  - name: 4 on the board
    set: {world: {clutter_on_board: 4}}
  - name: concrete
    set: {world: {ground_texture: concrete}}
  - name: grass
    set: {world: {ground_texture: grass}}
  - name: gravel
    set: {world: {ground_texture: gravel}}
  - name: floor
    set: {world: {ground_texture: floor}}
