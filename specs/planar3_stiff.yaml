seadesign: 1
name: planar3_stiff
description: >-
  The arm of planar3.yaml with joints for which the decentralised design is valid on the
  coupled arm: nominal link inertias at the upper end of what the arm presents (8 x [1, 0.176,
  0.051] kg m^2, payloads included), springs stiff enough that the spring-link frequency
  sqrt(k / m_n) = 110 rad/s stays above the loop (97/17/4.9 kN m/rad: torque-sensor joints
  rather than compliant SEAs), slow observers (12 rad/s). Then every eigenvalue of
  diag(m_n)^-1 M(q) over the scenarios lies inside the inertia ratio each joint tolerates alone
  (docs/engineering-notes.md, "The coupled arm reduces to single joints"). Position scenarios
  only: with these joints the ball contact saturates the drives.
sample_time: 0.0005
joints:
  - name: shoulder
    mode: position
    nominal:
      motor_inertia: 2.78
      motor_damping: 15.0
      stiffness: 96800.0
      link_inertia: 8.0
      link_damping: 0.05
    observer:
      bandwidth: 12.0
    design:              # slow region: the loop stays below sqrt(k / m_n) = 110 rad/s, which
      decay_rate: 5.0    # widens the inertia ratio a joint tolerates to <=0.001-2.9
      min_damping: 0.7
      max_natural_frequency: 100.0
    disturbance_bounds:
      matched: 2000.0
      mismatched: 8000.0
    torque_limit: 150.0
  - name: elbow
    mode: position
    nominal:
      motor_inertia: 1.5
      motor_damping: 8.0
      stiffness: 17008.0
      link_inertia: 1.4056
      link_damping: 0.03
    observer:
      bandwidth: 12.0
    design:              # slow region: the loop stays below sqrt(k / m_n) = 110 rad/s, which
      decay_rate: 5.0    # widens the inertia ratio a joint tolerates to <=0.001-2.9
      min_damping: 0.7
      max_natural_frequency: 100.0
    disturbance_bounds:
      matched: 1500.0
      mismatched: 4000.0
    torque_limit: 80.0
  - name: wrist
    mode: position
    nominal:
      motor_inertia: 0.8
      motor_damping: 4.0
      stiffness: 4898.0
      link_inertia: 0.4048
      link_damping: 0.01
    observer:
      bandwidth: 12.0
    design:              # slow region: the loop stays below sqrt(k / m_n) = 110 rad/s, which
      decay_rate: 5.0    # widens the inertia ratio a joint tolerates to <=0.001-2.9
      min_damping: 0.7
      max_natural_frequency: 100.0
    disturbance_bounds:
      matched: 1000.0
      mismatched: 1500.0
    torque_limit: 60.0
robot:
  gravity: 9.81
  tip_radius: 0.01
  links:
    - {length: 0.40, mass: 2.0, com: 0.200, inertia: 0.026667}
    - {length: 0.35, mass: 1.5, com: 0.175, inertia: 0.015313}
    - {length: 0.30, mass: 1.0, com: 0.150, inertia: 0.007500}
actual:                  # the simulated arm: nominal values perturbed, plus friction/hysteresis
  seed: 7
  uncertainty: {motor_inertia: 0.1, motor_damping: 0.2, stiffness: 0.05, link_damping: 0.3,
                link_mass: 0.1, link_inertia: 0.2}
  joints:
    - motor_friction: {coulomb: 1.0, static: 1.5, stribeck_velocity: 0.05}
      link_friction: {coulomb: 0.3, static: 0.4, stribeck_velocity: 0.05}
      hysteresis: {max_torque: 0.5, stiffness: 1000.0}
    - motor_friction: {coulomb: 0.8, static: 1.2, stribeck_velocity: 0.05}
      link_friction: {coulomb: 0.2, static: 0.3, stribeck_velocity: 0.05}
      hysteresis: {max_torque: 0.4, stiffness: 800.0}
    - motor_friction: {coulomb: 0.4, static: 0.6, stribeck_velocity: 0.05}
      link_friction: {coulomb: 0.1, static: 0.15, stribeck_velocity: 0.05}
      hysteresis: {max_torque: 0.2, stiffness: 500.0}
implementation:
  encoder_bits: 23
  motor_angle_noise: 2.0e-6
  link_angle_noise: 2.0e-6
  velocity: difference
  velocity_filter: 2000.0
  max_delay: 0.00025     # half a sample: with a whole sample of actuation delay the stretched
  seed: 1                # arm's light link-side mode (1318 rad/s open loop) goes unstable on the
scenarios:               # coupled arm (coupled check: +3.7 +/- 1345j 1/s; a kicked nonlinear
                         # loop held at q = 0 grows to the torque limits), though every joint
                         # alone holds it: stiff springs need a fast drive
  - name: regulation     # the paper's Fig. 3: steps at every joint, payloads added at 3 s
    duration: 10.0
    settle: 1.0
    references:
      - {type: step, steps: [{time: 0.5, value: 0.6}, {time: 6.0, value: 0.2}], transition: 0.6}
      - {type: step, steps: [{time: 1.0, value: 0.8}, {time: 6.5, value: 0.4}], transition: 0.6}
      - {type: step, steps: [{time: 1.5, value: -0.6}, {time: 7.0, value: 0.3}], transition: 0.6}
    payloads:
      - {link: 1, position: 0.175, mass: 1.0, time: 3.0}   # between joints 2 and 3
      - {link: 2, position: 0.30, mass: 2.5, time: 3.0}    # at the tip
    requirements:        # what the paper's figures show: millimetre-class link errors
      - {joint: shoulder, max_error: 0.01, max_saturation_time: 0.0}
      - {joint: elbow, max_error: 0.01, max_saturation_time: 0.0}
      - {joint: wrist, max_error: 0.01, max_saturation_time: 0.0}
  - name: tracking       # the paper's Fig. 4: sinusoids, payloads added at 3 s
    duration: 10.0
    settle: 1.0
    references:          # offset = amplitude and phase -pi/2: each starts at rest at 0
      - {type: sine, amplitude: 0.4, frequency: 0.4, offset: 0.4, phase: -1.5707963}
      - {type: sine, amplitude: 0.5, frequency: 0.5, offset: 0.5, phase: -1.5707963}
      - {type: sine, amplitude: 0.6, frequency: 0.6, offset: -0.6, phase: 1.5707963}
    payloads:
      - {link: 1, position: 0.175, mass: 1.0, time: 3.0}
      - {link: 2, position: 0.30, mass: 2.5, time: 3.0}
    requirements:        # what the paper's figures show: millimetre-class link errors
      - {joint: shoulder, max_error: 0.01, max_saturation_time: 0.0}
      - {joint: elbow, max_error: 0.01, max_saturation_time: 0.0}
      - {joint: wrist, max_error: 0.01, max_saturation_time: 0.0}
