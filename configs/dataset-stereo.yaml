# A stereo dataset (docs/rendering.md "More cameras"): cam0 and a partner 12 cm on its right,
# every ground-truth pass, short hovers and survey flights over the default world.
# make dataset CONFIG=configs/dataset-stereo.yaml N=2 (≈ 5 min on 2 cores at fast)
dataset:
  preset: fast
  seed: 3
  trajectories: [hover, survey]
  duration_s: 3.0             # 31 frames a camera
  shard_frames: 8
  threads_per_worker: 1
  rosbag: true
base:
  camera: {stereo_baseline_m: 0.12}
  render: {presets: {fast: {segmentation: true, normals: true, flow: true}}}
vary:
  - {key: world.sun_elevation_deg, uniform: [35.0, 65.0]}
  - {key: world.ground_texture, choice: [asphalt, concrete, gravel]}
