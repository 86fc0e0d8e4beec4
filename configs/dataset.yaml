# A dataset for VIO/SLAM/pose-network work: make dataset CONFIG=configs/dataset.yaml N=8
# (docs/datasets.md). Flight k flies trajectories[k % 4]; its seed and its draws of `vary`
# follow from dataset.seed and k alone.
dataset:
  preset: fast
  seed: 0
  trajectories: [hover, random, survey, aggressive]
  shard_frames: 10            # frames per unit of work sent to a render worker
  recycle_frames: 200         # a worker restarts its Blender after this many frames
  threads_per_worker: 1       # Cycles threads = CPUs each worker reserves
  gps_origin_lat_lon_alt: [-23.6437, -46.5277, 760.0]   # the board on the Earth (UFABC)
  rosbag: true
# every frame's ground truth beside cam0 (docs/rendering.md "Ground-truth passes"): class and
# instance segmentation, normals in the camera frame, the motion field to the neighbours
base:
  render: {presets: {fast: {segmentation: true, normals: true, flow: true}}}
  # a closed-loop flight's filter over sheets curled by up to 8 mm (the draw below): σ of the
  # curl the draw's RMS
  estimators: {ekf: {board_shape_std_m: [0.0046, 0.0015, 0.001]}}
vary:
  - {key: world.sun_elevation_deg, uniform: [25.0, 80.0]}
  - {key: world.sun_azimuth_deg, uniform: [0.0, 360.0]}
  - {key: world.sky_strength, uniform: [0.015, 0.045]}
  # the ground and what lies on it (docs/rendering.md "Ground and clutter")
  - {key: world.ground_texture, choice: [asphalt, concrete, grass, gravel, floor]}
  - {key: world.ground_texture_scale, uniform: [0.7, 1.4]}
  - {key: world.ground_seed, choice: [0, 1, 2, 3, 4, 5, 6, 7]}
  - {key: world.ground_wear, uniform: [0.0, 1.0]}
  - {key: world.ground_marking_offset_m, choice: [0.0, 1.6, 2.5]}
  - {key: world.clutter_density_m2, uniform: [0.0, 2.0]}
  - {key: world.clutter_seed, choice: [0, 1, 2, 3, 4, 5, 6, 7]}
  - {key: world.clutter_on_board, choice: [0, 0, 0, 1, 2]}
  - {key: world.curb_distance_m, choice: [0.0, 2.2, 3.0]}
  - {key: disturbances.wind.mean_W_m_s, uniform: [[-3.0, -3.0, 0.0], [3.0, 3.0, 0.0]]}
  # the camera's look (docs/rendering.md "Image sensor"): colour or mono, a camera unit of its
  # own, its PRNU, a housing's vignetting, with or without an optical low-pass filter, and
  # 0-2 stops less light (the gain, the noise)
  - {key: imaging.color_filter, choice: [rggb, mono]}
  - {key: imaging.olpf_px, choice: [0.0, 1.0]}
  - {key: imaging.sensor_seed, choice: [1, 2, 3, 4, 5, 6, 7, 8]}
  - {key: imaging.prnu_pct, uniform: [0.3, 1.0]}
  - {key: imaging.vignetting_mechanical_depth, uniform: [0.0, 0.3]}
  - {key: imaging.electrons_per_radiance_s, uniform: [1.2e+6, 4.8e+6]}
  # weather and the print: clouds whose shadows drift over the board, a sheet's curl
  - {key: world.cloud_cover, choice: [0.0, 0.0, 0.3, 0.6]}
  - {key: world.cloud_seed, choice: [0, 1, 2, 3, 4, 5, 6, 7]}
  - {key: board.curl_m, uniform: [0.0, 0.008]}
  - {key: board.backing, choice: [foam_board, cardboard]}   # what the sheet lies on
