---
format: flexid-log
format_version: 1
flexid_version: "0.1.0"
source: simulation
start_time_utc: "2026-12-13T14:31:17.419Z"
sample_period_s: 1.0000000000000000e-03
columns:
   - time_s
   - torque_cmd_Nm
   - torque_Nm
   - joint_ref_rad
   - ctrl_velocity_estimate_rad_s
   - joint_angle_rad
   - gauge1_per_m
   - gauge2_per_m
   - gauge3_per_m
   - tip_m
units:
   time_s: s
   torque_cmd_Nm: N m
   torque_Nm: N m
   joint_ref_rad: rad
   ctrl_velocity_estimate_rad_s: rad/s
   joint_angle_rad: rad
   gauge1_per_m: "1/m"
   gauge2_per_m: "1/m"
   gauge3_per_m: "1/m"
   tip_m: m
preset: ist-rig
elements: 1
input: "joint-prbs:amplitude=0.02,bits=9,hold=0.01,seed=1,start=0,offset=0,kp=45,kv=1"
seed: "6"
controller:
   type: joint-pd
   description: "tau = kp (joint_ref - joint_angle) - kv * velocity estimate (seed eq. 3.22); the estimate is the encoder's backward difference through a first-order low-pass"
   gains:
      kp: 45.
      kv: 1.
      velocity_filter_hz: 200.
sensors:
   encoder_counts_per_rev: 8000.
   gauge_positions_m:
      - 4.4999999999999998e-02
      - 1.7999999999999999e-01
      - 3.2000000000000001e-01
   gauge_gain:
      - 1.
      - 1.
      - 1.
   gauge_offset_per_m:
      - 0.
      - 0.
      - 0.
   gauge_noise_std_per_m:
      - 1.0000000000000000e-03
      - 1.0000000000000000e-03
      - 1.0000000000000000e-03
params:
   beam_length_m: 5.0000000000000000e-01
   beam_width_m: 1.0000000000000000e-03
   beam_height_m: 2.0000000000000000e-02
   beam_density_kg_m3: 7850.
   youngs_modulus_pa: 2.0900000000000000e+11
   hub_radius_m: 7.4999999999999997e-02
   hub_inertia_kg_m2: 1.3200000000000000e-03
   tip_mass_kg: 0.
   tip_inertia_kg_m2: 0.
   damping_model: modal
   modal_damping_ratios:
      - 1.0000000000000000e-02
      - 2.0000000000000000e-02
   rayleigh_mass_coefficient_per_s: 0.
   rayleigh_stiffness_coefficient_s: 0.
   joint_viscous_friction_n_m_s_per_rad: 2.0000000000000000e-03
   joint_coulomb_friction_n_m: 5.0000000000000001e-03
   joint_static_friction_n_m: 6.0000000000000001e-03
   torque_limit_n_m: 2.
   gauge_positions_m:
      - 4.4999999999999998e-02
      - 1.7999999999999999e-01
      - 3.2000000000000001e-01
extra:
   simulator: "nonlinear, CVODES, torque held over each sample period"
