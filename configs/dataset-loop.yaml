# Closed-loop flights for a dataset: each vehicle flies on its onboard ekf, which takes the
# poses of the frames Cycles renders as it flies (docs/datasets.md "How the work is done").
# make dataset CONFIG=configs/dataset-loop.yaml N=6; a flight per render worker.
dataset:
  preset: fast
  seed: 0
  trajectories: [hover, random]
  duration_s: 20.0
  threads_per_worker: 1
  calibration: rendered       # the calibrate stage's 70 views at the preset, cached
  rosbag: true
base:
  controller: {feedback: vision}
vary:
  - {key: world.sun_elevation_deg, uniform: [30.0, 75.0]}
  - {key: world.sun_azimuth_deg, uniform: [0.0, 360.0]}
  - {key: world.ground_texture, choice: [asphalt, concrete, grass, gravel, floor]}
  - {key: world.clutter_density_m2, uniform: [0.0, 2.0]}
  - {key: disturbances.wind.mean_W_m_s, uniform: [[-3.0, -3.0, 0.0], [3.0, 3.0, 0.0]]}
