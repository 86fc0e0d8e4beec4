# The world's variety on one contact sheet: make gallery (docs/gallery.jpg; ≈ 3-5 min on 2
# cores: a world for each ground and sun, one `fast` frame a tile). Each tile overlays `base`
# over configs/default.yaml, as a sweep's settings do, and shows one frame of its hover.
gallery:
  preset: fast
  seed: 0
  time_s: 0.2
base:
  disturbances: {wind: {mean_W_m_s: [0.0, 0.0, 0.0], turbulence: none}}   # the set-point view
tiles:
  - {name: "asphalt, sun 55° (the default), 3 m", set: {}}
  - name: "concrete slabs, 3 m"
    set: {world: {ground_texture: concrete}}
  - name: "a lawn of 3-D tufts, 3 m"
    set: {world: {ground_texture: grass}}
  - name: "gravel at 06:45, UFABC, 22 Dec (a clock's sun at 18°, through the air)"
    set: {world: {ground_texture: gravel, sun_position: clock, local_time: "06:45",
                  sun_colour: air_mass}, imaging: {white_balance: none}}
  - name: "an indoor floor of tiles, 3 m"
    set: {world: {ground_texture: floor}}
  - name: "the vehicle's shadow: sun 84°, 3 m"
    set: {world: {sun_elevation_deg: 84.0, sun_azimuth_deg: 60.0}}
  - name: "shadow across the board: sun 80°, 2 m"
    set: {world: {sun_elevation_deg: 80.0, sun_azimuth_deg: 200.0}, sim: {altitude_m: 2.0}}
  - name: "scattered clouds (cover 0.4): their shadow on the board"
    set: {world: {cloud_cover: 0.4, cloud_scale_m: 1.5}}
  - name: "overcast: a full cover stops the sun"
    set: {world: {cloud_cover: 1.0, cloud_opacity: 1.0, sky_strength: 0.1},
          imaging: {electrons_per_radiance_s: 1.2e+6}}
  - name: "near: 1.5 m, the print on cardboard"
    set: {sim: {altitude_m: 1.5}, board: {backing: cardboard}}
  - name: "far: 6 m (the clutter, the line)"
    set: {sim: {altitude_m: 6.0}}
  - name: "a kerb (top) and a painted line (bottom) beside the board"
    set: {world: {curb_distance_m: 0.55, ground_marking_offset_m: 0.55}}
  - name: "a worn car park: dense clutter, 3 leaves on the board"
    set: {world: {ground_wear: 1.0, clutter_density_m2: 3.0, clutter_on_board: 3}}
  - name: "a mono camera, 3 m"
    set: {imaging: {color_filter: mono}}
  - name: "the ideal camera (configs/paper.yaml's look), 3 m"
    set: {imaging: {enabled: false}}
  - name: "indoors: LED panels (~1,000 lux), 20 ms at ISO ≈ 1,000"
    set: {world: {lighting: indoor, ground_texture: floor, clutter_density_m2: 0.1},
          imaging: {exposure_time: auto}}
