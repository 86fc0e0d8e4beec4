# The camera effects one at a time (docs/rendering.md "Camera effects, one at a time"):
# make sweep CONFIG=configs/sweep-camera.yaml (6 renders of 51 paper-preset frames: ~1.2 h on
# 2 cores; the other settings reuse them).
sweep:
  trajectory: survey
  duration_s: 5.0             # 51 frames at 10 Hz
  seeds: [0]
  preset: paper
  calibration: synthetic      # exact views through the same lens: the calibration is not the study
base:                         # the realistic flight of configs/default.yaml, moving fast:
  board: {curl_m: 0.0, sag_m: 0.0, waviness_m: 0.0}   # measured on a flat print (before the sheet had a shape)
  estimators: {ekf: {board_shape_std_m: [0.0, 0.0, 0.0]}}   # and a filter that knows it is flat
  trajectories:               # a lemniscate of ±1 m in 4 s, flown at 0.46 m/s (up to 0.87 m/s)
    survey: {survey_amplitude_m: 1.0, survey_period_s: 4.0}
  # the ideal camera, every key pinned (whatever configs/default.yaml says): no exposure time,
  # global shutter, exact timing and mounting, no lens, no latency
  # and `paper` as it was until 2026-12-18 (the mesh board, 8 samples)
  render: {presets: {paper: {motion_blur: false, shutter_s: 0.0, pixel_filter: blackman_harris,
                            pixel_filter_width_px: 1.5, samples: 8, texture_interpolation: Smart,
                            board_texels_per_square: 0}}}   # the 2026-12-15 filter
  camera: {readout_ms: 0.0, time_offset_ms: 0.0, mount_error_euler321_deg: [0.0, 0.0, 0.0],
           mount_error_m: [0.0, 0.0, 0.0], distortion_k1_k2_p1_p2_k3: [0.0, 0.0, 0.0, 0.0, 0.0]}
  vision: {latency_ms: 0.0, calibration: {distortion: fixed_zero}}
  imaging:                    # the ideal camera, through the sensor model so every row keeps its
    enabled: true             # linear frames: no noise, no black level, 16-bit ADC, fixed exposure
    shot_noise: false         # = Blender's own sRGB encoding to one code value (tested)
    read_noise_e: 0.0
    dark_offset_dn: 0.0
    adc_bits: 16
    exposure: fixed
    reference_radiance: 1.0
    target_fraction: 1.0
    iso: 100.0
    base_iso: 100.0
    output_bits: 8
    jpeg_quality: 0
    white_balance: none
    color_filter: rgb         # and none of the camera's look: three values a pixel, no
    vignetting_cos4: false    # vignetting, no fixed pattern
    vignetting_mechanical_depth: 0.0
    prnu_pct: 0.0
    dsnu_e: 0.0
    dark_current_e_s: 0.0
    hot_pixel_fraction: 0.0
    olpf_px: 0.0
settings:
  - {name: ideal camera, set: {}}
  - name: exposure 2 ms
    set: {render: {presets: {paper: {motion_blur: true, shutter_s: 0.002}}}}
  - name: exposure 8 ms
    set: {render: {presets: {paper: {motion_blur: true, shutter_s: 0.008}}}}
  - name: rolling shutter 20 ms
    set: {camera: {readout_ms: 20.0}}
  - name: sensor noise             # IMX264 class (configs/default.yaml imaging), auto exposure
    set: {imaging: {shot_noise: true, full_well_e: 10500.0, read_noise_e: 2.5,  # in the sun:
                    dark_offset_dn: 64.0, adc_bits: 12, exposure: auto}}       # ISO ≈ 125
  - name: sensor noise, 1/16 light  # a 16th of the light (four stops darker): auto exposure
    set: {imaging: {shot_noise: true, full_well_e: 10500.0, read_noise_e: 2.5,  # takes 16x the
                    dark_offset_dn: 64.0, adc_bits: 12, exposure: auto,        # gain, 1/16 of
                    electrons_per_radiance_s: 2.625e+5}}      # the electrons
  - name: the camera's look         # configs/default.yaml's: RGGB demosaiced, cos^4 vignetting,
    set: {imaging: {color_filter: rggb, demosaic: edge_aware, vignetting_cos4: true,  # the
                    prnu_pct: 0.6, dsnu_e: 1.5, dark_current_e_s: 5.0,       # fixed pattern
                    hot_pixel_fraction: 5.0e-5, hot_pixel_e_s: 2.0e+5, olpf_px: 1.0}}
  - name: JPEG 75
    set: {imaging: {jpeg_quality: 75}}
  - name: time offset 5 ms
    set: {camera: {time_offset_ms: 5.0}}
  - name: latency 30 ms
    set: {vision: {latency_ms: 30.0}}
  - name: mount error 0.2 deg
    set: {camera: {mount_error_euler321_deg: [0.2, 0.0, 0.0]}}
  - name: distortion, zero-distortion calibration
    set: {camera: {distortion_k1_k2_p1_p2_k3: [-0.08, 0.02, 0.0006, -0.0004, 0.0]}}
  - name: distortion, free calibration
    set: {camera: {distortion_k1_k2_p1_p2_k3: [-0.08, 0.02, 0.0006, -0.0004, 0.0]},
          vision: {calibration: {distortion: free}}}
