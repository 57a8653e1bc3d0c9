# The seed's validation runs (ch. 3 and 4) as one repeatable scenario file (docs/scenarios.md).
# Controllers are designed from the undamped "ist" design model and run on the simulated rig
# ("ist-rig": damping, joint friction, torque limit, nonlinear).
name: seed-validation
plant:
  preset: ist-rig
  elements: 1
design:
  preset: ist
task:
  # seed sec. 3.3: yf = -0.35 m ...
  yf_m: -0.35
  # ... in tf = 2.7 s
  tf_s: 2.7
  duration_s: 5.0
  # seed sec. 4.1.3, first path (eq. 4.21), validation values
  path:
    kind: smooth_step
    # pi / 8
    yf: 0.39269908
    wd: 7
    speed: 1
controllers:
  inversion_pd:
    # torque input + joint PD, seed sec. 3.3.1
    type: inversion
    kp: 4
    kv: 0.03
  inversion_joint:
    # joint-angle input, seed sec. 3.3.2
    type: inversion-joint
    joint_pole_rad_s: -50
scenarios:
  nominal:
    repetitions: 1
  # seed figs. 3.7-3.9
  disturbance_0p002:
    disturbance:
      start_s: 1.0
      end_s: 2.4
      torque_Nm: 0.002
  # ten times more... and more: the seed's limit discussion
  disturbance_0p1:
    disturbance:
      start_s: 1.0
      end_s: 2.4
      torque_Nm: 0.1
  # seed figs. 3.13-3.15
  measurement_noise_1pct:
    measurement_noise:
      fraction: 0.01
    repetitions: 3
  # seed eq. (3.21), see docs/seed-deviations.md
  numerator_plus_10pct:
    model_error:
      numerator_scale: 1.1
  parameter_spread:
    model_error:
      parameter_spread:
        hub_inertia_kg_m2: 0.05
        youngs_modulus_pa: 0.03
    repetitions: 3
limits:
  rms_error_m: 0.01
  peak_error_m: 0.03
  residual_vibration_m: 0.002
  peak_torque_Nm: 2.0
  settling_time_s: 4.0
monte_carlo:
  seed: 2007
settle_band_m: 0.005
