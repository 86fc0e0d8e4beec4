# The optical low-pass filter (docs/rendering.md "Image sensor", imaging.olpf_px): the default
# camera (RGGB, edge-aware demosaic, its whole look) in the default world at `fast` on a moving
# flight, with none, a weak and the usual one-pixel filter, and a mono sensor with and without
# it. One render: every row is developed from the same linear frames.
# make sweep CONFIG=configs/sweep-olpf.yaml (≈ 4 min on 2 cores).
sweep:
  trajectory: survey
  duration_s: 5.0             # 51 frames at 10 Hz
  seeds: [0]
  preset: fast
  calibration: synthetic      # exact views through the same lens: the calibration is not the study
base:
  render: {presets: {fast: {samples: 4, supersample: 1, denoiser: openimagedenoise, denoiser_quality: balanced, denoiser_prefilter: fast}}}  # fast as it was measured here (2026-12-22 to 12-25)
  trajectories:               # a lemniscate of ±1 m in 4 s (configs/sweep-camera-look.yaml's)
    survey: {survey_amplitude_m: 1.0, survey_period_s: 4.0}
settings:
  - {name: no optical low-pass filter, set: {imaging: {olpf_px: 0.0}}}
  - {name: OLPF 0.5 px, set: {imaging: {olpf_px: 0.5}}}
  - {name: OLPF 1 px (configs/default.yaml), set: {}}
  - {name: "mono sensor, a third of the light, no OLPF",
     set: {imaging: {color_filter: mono, electrons_per_radiance_s: 1.6e+6, olpf_px: 0.0}}}
  - {name: "mono sensor, a third of the light, OLPF 1 px",
     set: {imaging: {color_filter: mono, electrons_per_radiance_s: 1.6e+6}}}
