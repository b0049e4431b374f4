seadesign: 1
name: ur5
description: >-
  Universal Robots UR5 as published in example-robot-data (pip install 'seadesign[robots]'),
  with a series elastic actuator at each of its six joints: a 2e-5 kg m^2 rotor behind a 100:1
  gearbox (reflected motor inertia 0.2 kg m^2), springs of 3000 N m/rad, nominal link inertias
  the arm's mass-matrix diagonal at the zero posture (wrist_3 floored at 0.02). Torque limits
  are the URDF's <limit effort> (150 N m, 28 N m for the wrist). A position scenario: shoulder
  lift and elbow steps, a 1 kg payload at the tool flange at 1.5 s. The gains are not tuned.
sample_time: 0.001
joints:
  - name: shoulder_pan_joint
    mode: position
    nominal: {motor_inertia: 0.2, motor_damping: 1.0, stiffness: 3000.0, link_inertia: 4.4,
              link_damping: 0.05}
    observer: {bandwidth: 60.0}
    design: {decay_rate: 5.0, min_damping: 0.7, max_natural_frequency: 40.0}
    disturbance_bounds: {matched: 500.0, mismatched: 1000.0}
  - name: shoulder_lift_joint
    mode: position
    nominal: {motor_inertia: 0.2, motor_damping: 1.0, stiffness: 3000.0, link_inertia: 4.0,
              link_damping: 0.05}
    observer: {bandwidth: 60.0}
    design: {decay_rate: 5.0, min_damping: 0.7, max_natural_frequency: 40.0}
    disturbance_bounds: {matched: 500.0, mismatched: 1000.0}
  - name: elbow_joint
    mode: position
    nominal: {motor_inertia: 0.2, motor_damping: 1.0, stiffness: 3000.0, link_inertia: 0.84,
              link_damping: 0.05}
    observer: {bandwidth: 60.0}
    design: {decay_rate: 5.0, min_damping: 0.7, max_natural_frequency: 40.0}
    disturbance_bounds: {matched: 500.0, mismatched: 1000.0}
  - name: wrist_1_joint
    mode: position
    nominal: {motor_inertia: 0.2, motor_damping: 1.0, stiffness: 3000.0, link_inertia: 0.24,
              link_damping: 0.05}
    observer: {bandwidth: 60.0}
    design: {decay_rate: 5.0, min_damping: 0.7, max_natural_frequency: 40.0}
    disturbance_bounds: {matched: 500.0, mismatched: 1000.0}
  - name: wrist_2_joint
    mode: position
    nominal: {motor_inertia: 0.2, motor_damping: 1.0, stiffness: 3000.0, link_inertia: 0.25,
              link_damping: 0.05}
    observer: {bandwidth: 60.0}
    design: {decay_rate: 5.0, min_damping: 0.7, max_natural_frequency: 40.0}
    disturbance_bounds: {matched: 500.0, mismatched: 1000.0}
  - name: wrist_3_joint
    mode: position
    nominal: {motor_inertia: 0.2, motor_damping: 1.0, stiffness: 3000.0, link_inertia: 0.02,
              link_damping: 0.05}
    observer: {bandwidth: 60.0}
    design: {decay_rate: 5.0, min_damping: 0.7, max_natural_frequency: 40.0}
    disturbance_bounds: {matched: 500.0, mismatched: 1000.0}
robot:
  urdf: package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf
  base_link: world        # the URDF's root: world_joint fixes base_link to it
  tip_link: tool0         # a massless frame link 0.0823 m out of wrist_3_link
  gravity: 9.81
scenarios:
  - name: payload_step
    duration: 3.0
    settle: 0.5
    mode: position
    references:           # absolute angles, rad; the arm starts at rest at the zero posture
      - {type: constant, value: 0.0}
      - {type: step, steps: [{time: 0.3, value: -0.2}], transition: 0.6}
      - {type: step, steps: [{time: 0.3, value: 0.3}], transition: 0.6}
      - {type: constant, value: 0.0}
      - {type: constant, value: 0.0}
      - {type: constant, value: 0.0}
    payloads:             # 1 kg at the tool flange (tool0: 0.0823 m along wrist_3_link's y)
      - {link: 5, position: 0.0823, mass: 1.0, time: 1.5}
