# The paper's idealised conditions, for the reproduction (make paper uses this file): still air,
# instantaneous noiseless motors, the controller flying on the true state, the integrators and
# filters started on the truth, Table II's sensors without a turn-on bias, and the paper's
# reading of eq. 8 (the step k-1 → k integrates the accelerometer sample stamped k).
disturbances:
  wind: {mean_W_m_s: [0.0, 0.0, 0.0], turbulence: none}
  motors: {time_constant_s: 0.0, thrust_noise_frac: 0.0}
  vibration: {accel_amplitude_m_s2: 0.0, gyro_amplitude_rad_s: 0.0}
sensors:
  accel: {turn_on_bias_std: 0.0}
  gyro: {turn_on_bias_std: 0.0}
  mag: {turn_on_bias_std: 0.0}
controller:
  feedback: truth
estimators:
  conventional: {accel_sample: current}
  ekf: {initialisation: truth}
