# The world's variety on one contact sheet: make gallery (docs/gallery.png; ≈ 2-4 min on 2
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
  - name: "concrete, 3 m"
    set: {world: {ground_texture: concrete}}
  - name: "grass, 3 m"
    set: {world: {ground_texture: grass}}
  - name: "the vehicle's shadow: sun 84°, 3 m"
    set: {world: {sun_elevation_deg: 84.0, sun_azimuth_deg: 60.0}}
  - name: "shadow across the board: sun 80°, 2 m"
    set: {world: {sun_elevation_deg: 80.0, sun_azimuth_deg: 200.0}, sim: {altitude_m: 2.0}}
  - name: "scattered clouds (cover 0.4): their shadow on the board"
    set: {world: {cloud_cover: 0.4, cloud_scale_m: 1.5}}
  - name: "overcast: a full cover stops the sun"
    set: {world: {cloud_cover: 1.0, cloud_opacity: 1.0, sky_strength: 0.1},
          imaging: {electrons_per_radiance_s: 1.2e+6}}
  - name: "near: 1.5 m"
    set: {sim: {altitude_m: 1.5}}
  - name: "far: 6 m"
    set: {sim: {altitude_m: 6.0}}
  - name: "a mono camera, 3 m"
    set: {imaging: {color_filter: mono}}
  - name: "the ideal camera (configs/paper.yaml's look), 3 m"
    set: {imaging: {enabled: false}}
  - name: "dim (1/16 light, ISO ≈ 2000), 3 m"
    set: {imaging: {electrons_per_radiance_s: 3.0e+5}}
