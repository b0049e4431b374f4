seadesign: 1
name: bench_scen
description: >-
  The bench SEA of specs/bench_sea.yaml with a region that tolerates differenced velocities
  (delay margin ~1.4 ms), on a horizontal test bench (a 0.4 m, 1.2 kg link; no gravity) with
  model mismatch, friction, hysteresis and 23-bit encoders: position regulation and tracking,
  and force regulation with the link pressing on a soft and on a stiff ball.
sample_time: 0.0005
joints:
  - name: joint1
    mode: position
    nominal:
      motor_inertia: 2.78
      motor_damping: 15.0
      stiffness: 5000.0
      link_inertia: 0.07
      link_damping: 0.005
    observer:
      bandwidth: 120.0
    design:
      decay_rate: 15.0
      min_damping: 0.7
      max_natural_frequency: 160.0
    disturbance_bounds:
      matched: 1000.0
      mismatched: 1000.0
    torque_limit: 300.0
    force_regulariser: {stiffness: 1.0, damping: 0.1}
robot:
  gravity: 0.0
  tip_radius: 0.01
  links:
    - {length: 0.4, mass: 1.2, com: 0.2, inertia: 0.022}   # 0.07 kg m^2 about the joint
actual:
  seed: 3
  uncertainty: {motor_inertia: 0.1, motor_damping: 0.2, stiffness: 0.05, link_damping: 0.3,
                link_mass: 0.1, link_inertia: 0.2}
  joints:
    - motor_friction: {coulomb: 1.0, static: 1.5, stribeck_velocity: 0.05}
      link_friction: {coulomb: 0.3, static: 0.4, stribeck_velocity: 0.05}
      hysteresis: {max_torque: 0.5, stiffness: 1000.0}
implementation:
  encoder_bits: 23
  motor_angle_noise: 2.0e-6
  link_angle_noise: 2.0e-6
  velocity: difference
  velocity_filter: 2000.0
  seed: 1
scenarios:
  - name: regulation
    duration: 4.0
    settle: 1.0
    references:
      - {type: step, steps: [{time: 0.5, value: 0.5}, {time: 2.5, value: -0.2}], transition: 0.4}
    requirements:
      - {joint: joint1, max_error: 2.0e-3, rms_error: 1.0e-3, max_torque: 250.0,
         max_saturation_time: 0.0, min_yield: 0.95}   # of the drawn plants (verify --sweep N)
  - name: tracking
    duration: 4.0
    settle: 1.0
    references:
      - {type: sine, amplitude: 0.5, frequency: 0.5, offset: 0.5, phase: -1.5707963}
    requirements:
      - {joint: joint1, max_error: 1.0e-3, rms_error: 2.0e-4, max_torque: 250.0, min_yield: 0.95}
  - name: force_soft
    duration: 4.0
    settle: 1.0
    mode: force
    references:          # 0.4 m lever: 4 N m = 10 N on the ball, 8 N m = 20 N
      - {type: step, relative: true, steps: [{time: 0.5, value: 4.0}, {time: 2.5, value: 8.0}], transition: 0.3}
    ball: {center: [0.4, 0.06], radius: 0.05, stiffness: 2000.0, damping: 20.0}
  - name: force_stiff
    duration: 4.0
    settle: 1.0
    mode: force
    references:
      - {type: step, relative: true, steps: [{time: 0.5, value: 4.0}, {time: 2.5, value: 8.0}], transition: 0.3}
    ball: {center: [0.4, 0.06], radius: 0.05, stiffness: 50000.0, damping: 200.0}
