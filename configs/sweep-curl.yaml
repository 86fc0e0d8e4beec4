# The print's curl (docs/rendering.md "The print as an object"): what a sheet that is not flat
# costs PnP, which assumes the printed plane, on the default hover at 3 m at `fast`. The
# corner errors are against the true corners on the curled surface (the exported ground
# truth); PnP and the ekf see the plane. Each curl is its own world and render.
# make sweep CONFIG=configs/sweep-curl.yaml (≈ 10 min on 2 cores).
sweep:
  trajectory: hover
  duration_s: 3.0             # 31 frames at 10 Hz
  seeds: [0]
  preset: fast
  calibration: synthetic      # exact views through the same lens: the calibration is not the study
base:
  render: {presets: {fast: {samples: 1, supersample: 1, denoiser: openimagedenoise, denoiser_quality: high, denoiser_prefilter: accurate}}}  # fast as it was measured here (2026-12-18 to 12-22)
  board: {curl_m: 0.0, sag_m: 0.0, waviness_m: 0.0}
settings:
  - {name: flat, set: {}}
  - name: curl 2 mm
    set: {board: {curl_m: 0.002}}
  - name: curl 5 mm
    set: {board: {curl_m: 0.005}}
  - name: curl 10 mm
    set: {board: {curl_m: 0.01}}
  - name: the default sheet (curl 3, sag 1, waves 0.5 mm)
    set: {board: {curl_m: 0.003, sag_m: 0.001, waviness_m: 0.0005}}
