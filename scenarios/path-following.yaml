# Seed sec. 4.1.3 validation of the path-following (internal model) controller: white-noise
# torque (power 0.1 and 1, 0.1 s hold) and a 1 N m step torque of period 2 s.
name: path-following
plant:
  preset: ist-rig
design:
  preset: ist
task:
  yf_m: 0.39269908
  tf_s: 5.0
  duration_s: 8.0
  path:
    # seed eq. (4.21), wd = 7, yf = pi/8
    kind: smooth_step
    yf: 0.39269908
    wd: 7
    speed: 1
controllers:
  pf_imc:
    type: pf-imc
scenarios:
  nominal: {}
  white_noise_0p1:
    white_noise_torque:
      power: 0.1
      hold_s: 0.1
    repetitions: 2
  white_noise_1:
    white_noise_torque:
      power: 1
      hold_s: 0.1
  step_torque_1Nm_2s:
    step_torque:
      amplitude_Nm: 1
      period_s: 2
limits:
  rms_error_m: 0.05
  peak_torque_Nm: 5.0
monte_carlo:
  seed: 2007
