# `paper` against the `high` reference in the default world (the vehicle, the curled print,
# the ground with wear and clutter, the physical sky, the camera's look): the first 6 frames
# of the default hover at 1920 x 1080, the same frames for both, in the same run. The world
# issue's bound: paper ≤ 6 s a frame with a PnP error within 25 % of high's. `high` is
# paper's resolution with high's sampling (render.presets.high). make sweep
# CONFIG=configs/sweep-paper-world.yaml (≈ 1-2 h on 2 cores: high costs 10-25 min a frame).
sweep:
  trajectory: hover
  duration_s: 0.5             # 6 frames
  seeds: [0]
  preset: paper
  calibration: synthetic      # exact views through the same lens: the calibration is not the study
  baseline: high              # report.md: each setting's PnP error × high's, paired frames
settings:
  - name: paper
    set: {}
  - name: high
    set: {render: {presets: {paper: {samples: 128, adaptive_threshold: 0.005,
                                     denoiser: openimagedenoise, pixel_filter: blackman_harris,
                                     pixel_filter_width_px: 1.5, max_bounces: 8,
                                     texture_interpolation: Smart, board_texels_per_square: 0}}}}
  # what might bring `paper` within 25 % of `high` (docs/results/2026-12-25-paper-world.md)
  - name: paper, 128 texels
    set: {render: {presets: {paper: {board_texels_per_square: 128}}}}
  - name: paper, 2 samples
    set: {render: {presets: {paper: {samples: 2}}}}
  - name: paper, 2 samples, 128 texels
    set: {render: {presets: {paper: {samples: 2, board_texels_per_square: 128}}}}
