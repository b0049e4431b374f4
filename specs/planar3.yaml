seadesign: 1
name: planar3
description: >-
  Three-link planar arm in a vertical plane with an SEA at every joint (the paper's 3-DOF
  example). Nominal link inertias are the diagonal of the arm's inertia matrix at the
  stretched-out posture (links 0.40/0.35/0.30 m, 2.0/1.5/1.0 kg), reflected to the joint side;
  motors and springs are of the size of the open SEA benchmark (gear 1:100).
sample_time: 0.0005
joints:
  - name: shoulder
    mode: position
    nominal:
      motor_inertia: 2.78
      motor_damping: 15.0
      stiffness: 5000.0
      link_inertia: 1.2
      link_damping: 0.05
    observer:
      bandwidth: 300.0
    design:
      decay_rate: 30.0
      min_damping: 0.7
      max_natural_frequency: 400.0
    disturbance_bounds:      # gravity and coupling of ~30 N m at ~1 Hz: 30 (2 pi)^3 ~ 7.4e3
      matched: 2000.0
      mismatched: 8000.0
  - name: elbow
    mode: position
    nominal:
      motor_inertia: 1.5
      motor_damping: 8.0
      stiffness: 3000.0
      link_inertia: 0.32
      link_damping: 0.03
    observer:
      bandwidth: 300.0
    design:
      decay_rate: 30.0
      min_damping: 0.7
      max_natural_frequency: 400.0
    disturbance_bounds:
      matched: 1500.0
      mismatched: 4000.0
  - name: wrist
    mode: position
    nominal:
      motor_inertia: 0.8
      motor_damping: 4.0
      stiffness: 2000.0
      link_inertia: 0.03
      link_damping: 0.01
    observer:
      bandwidth: 300.0
    design:
      decay_rate: 30.0
      min_damping: 0.7
      max_natural_frequency: 400.0
    disturbance_bounds:
      matched: 1000.0
      mismatched: 1500.0
