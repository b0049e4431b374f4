seadesign: 1
name: bench_force
description: >-
  Two copies of the bench SEA in one spec, one under force (spring-torque) control and one
  under position control: shows that the two modes mix, and exercises explicit observer poles.
sample_time: 0.0005
joints:
  - name: torque_axis
    mode: force
    nominal:
      motor_inertia: 2.78
      motor_damping: 15.0
      stiffness: 5000.0
      link_inertia: 0.07
      link_damping: 0.005
    observer:
      poles: [-165.0, {re: -140.0, im: 70.0}]   # 0.47 x the first design's, which did not
    design:                                     # hold with one sample of delay
      decay_rate: 40.0
      min_damping: 0.6
      max_natural_frequency: 210.0
    disturbance_bounds:
      matched: 1000.0
      mismatched: 20000.0   # contact with an environment of 2000 N m/rad at ~1 Hz
  - name: position_axis
    mode: position
    nominal:
      motor_inertia: 2.78
      motor_damping: 15.0
      stiffness: 5000.0
      link_inertia: 0.07
      link_damping: 0.005
    observer:
      bandwidth: 140.0
    design:
      decay_rate: 25.0
      min_damping: 0.75
      max_natural_frequency: 200.0
    disturbance_bounds:
      matched: 1000.0
      mismatched: 1000.0
