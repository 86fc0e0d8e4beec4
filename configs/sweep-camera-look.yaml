# The camera's own look (docs/rendering.md "Image sensor"), one element at a time and all
# together, in the default world at `fast` on a moving flight; and the exposure time with the
# noise its photon count brings, in a sixteenth of the light (four stops: an overcast day).
# The baseline is the default sensor with its look off (three values a pixel, no vignetting, no
# fixed pattern; shot and read noise and auto gain on). Only the exposure rows render again
# (their blur); every other row is developed from the baseline's linear frames.
# make sweep CONFIG=configs/sweep-camera-look.yaml (≈ 15-20 min on 2 cores).
sweep:
  trajectory: survey
  duration_s: 5.0             # 51 frames at 10 Hz
  seeds: [0]
  preset: fast
  calibration: synthetic      # exact views through the same lens: the calibration is not the study
base:
  render: {presets: {fast: {samples: 1, supersample: 1, denoiser: openimagedenoise, denoiser_quality: high, denoiser_prefilter: accurate}}}  # fast as it was measured here (2026-12-18 to 12-22)
  board: {curl_m: 0.0, sag_m: 0.0, waviness_m: 0.0}   # measured on a flat print (before the sheet had a shape)
  estimators: {ekf: {board_shape_std_m: [0.0, 0.0, 0.0]}}   # and a filter that knows it is flat
  trajectories:               # a lemniscate of ±1 m in 4 s, flown at 0.46 m/s (up to 0.87 m/s)
    survey: {survey_amplitude_m: 1.0, survey_period_s: 4.0}
  imaging: {enabled: true, color_filter: rgb, vignetting_cos4: false, white_balance: none,
            vignetting_mechanical_depth: 0.0, prnu_pct: 0.0, dsnu_e: 0.0, dark_current_e_s: 0.0,
            hot_pixel_fraction: 0.0, olpf_px: 0.0}
settings:
  - {name: the sensor without its look, set: {}}
  - name: vignetting cos^4
    set: {imaging: {vignetting_cos4: true}}
  - name: vignetting cos^4 + mechanical 0.5 from 0.6
    set: {imaging: {vignetting_cos4: true, vignetting_mechanical_start: 0.6,
                    vignetting_mechanical_depth: 0.5}}
  - name: RGGB, bilinear demosaic
    set: {imaging: {color_filter: rggb, demosaic: bilinear}}
  - name: RGGB, edge-aware demosaic
    set: {imaging: {color_filter: rggb, demosaic: edge_aware}}
  - name: RGGB, edge-aware demosaic, optical low-pass filter 1 px
    set: {imaging: {color_filter: rggb, demosaic: edge_aware, olpf_px: 1.0}}
  - name: optical low-pass filter 1 px (three values a pixel)
    set: {imaging: {olpf_px: 1.0}}
  - name: mono sensor, the colour camera's aperture   # 3x the light at base gain: clipped
    set: {imaging: {color_filter: mono}}
  - name: mono sensor, a third of the light (1.6 stops down)
    set: {imaging: {color_filter: mono, electrons_per_radiance_s: 1.6e+6}}
  - name: white balance (white patch)
    set: {imaging: {white_balance: white_patch}}
  - name: fixed pattern (PRNU 0.6 %, DSNU 1.5 e-, hot pixels)
    set: {imaging: {prnu_pct: 0.6, dsnu_e: 1.5, dark_current_e_s: 5.0,
                    hot_pixel_fraction: 5.0e-5, hot_pixel_e_s: 2.0e+5}}
  - name: the whole look (configs/default.yaml)
    set: {imaging: {color_filter: rggb, demosaic: edge_aware, vignetting_cos4: true,
                    white_balance: white_patch, prnu_pct: 0.6, dsnu_e: 1.5, dark_current_e_s: 5.0,
                    hot_pixel_fraction: 5.0e-5, hot_pixel_e_s: 2.0e+5, olpf_px: 1.0}}
  - name: 1/16 light, 2 ms
    set: {imaging: {electrons_per_radiance_s: 3.0e+5}}
  - name: 1/16 light, 0.5 ms
    set: {imaging: {electrons_per_radiance_s: 3.0e+5},
          render: {presets: {fast: {shutter_s: 0.0005}}}}
  - name: 1/16 light, 8 ms
    set: {imaging: {electrons_per_radiance_s: 3.0e+5},
          render: {presets: {fast: {shutter_s: 0.008}}}}
