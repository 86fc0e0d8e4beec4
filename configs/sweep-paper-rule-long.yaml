# The world issue's rule for `paper` (its PnP error within 25 % of `high`'s on the same frames
# of the default world) on 10 frames spread over 4.5 s of the default hover instead of
# configs/sweep-paper-world.yaml's first 6 (0.5 s: nearly one view). The camera runs at 2 Hz
# (every 50th system step) so the frames are 0.5 s apart; the world, the vehicle, the camera's
# look and the synthetic calibration are the default's, as there. `high` is paper's resolution
# with high's sampling (render.presets.high: 128 samples, OpenImageDenoise, the mesh board).
# make sweep CONFIG=configs/sweep-paper-rule-long.yaml (≈ 1.5-2 h on 2 cores, most of it `high`).
sweep:
  trajectory: hover
  duration_s: 4.5             # 10 frames at 2 Hz
  seeds: [0]
  preset: paper
  calibration: synthetic      # exact views through the same lens: the calibration is not the study
  baseline: high              # report.md: each setting's PnP error × high's, paired frames
base:
  sim: {camera_every_n_steps: 50}
settings:
  - name: paper
    set: {}
  - name: paper, the mesh board (no texture filter)
    set: {render: {presets: {paper: {board_texels_per_square: 0}}}}
  - name: paper, 2 x 2 sub-pixels of one sample (4 x its rays)
    set: {render: {presets: {paper: {supersample: 2}}}}
  - name: high
    set: {render: {presets: {paper: {samples: 128, adaptive_threshold: 0.005,
                                     denoiser: openimagedenoise, pixel_filter: blackman_harris,
                                     pixel_filter_width_px: 1.5, max_bounces: 8,
                                     texture_interpolation: Smart, board_texels_per_square: 0}}}}
