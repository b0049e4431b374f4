seadesign: 1
name: ur5
description: >-
  Universal Robots UR5 as published in example-robot-data (pip install 'seadesign[robots]'),
  with a series elastic actuator at each of its six joints: at the base, shoulder and elbow a
  2e-5 kg m^2 rotor behind a 100:1 gearbox (reflected motor inertia 0.2 kg m^2) and springs of
  3000 N m/rad; at the wrists a 5e-6 kg m^2 rotor (0.05 kg m^2) and springs of 300 N m/rad.
  Nominal link inertias are the arm's mass-matrix diagonal at the zero posture (wrist_3 floored
  at 0.02). Torque limits are the URDF's <limit effort> (150 N m, 28 N m for the wrists). The
  arm-level law's gains are designed by synth (robot.control lists none). A position scenario:
  shoulder lift and elbow steps, a 1 kg payload at the tool flange at 1.5 s.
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
    nominal: {motor_inertia: 0.05, motor_damping: 0.25, stiffness: 300.0, link_inertia: 0.24,
              link_damping: 0.05}
    observer: {bandwidth: 60.0}
    design: {decay_rate: 5.0, min_damping: 0.7, max_natural_frequency: 40.0}
    disturbance_bounds: {matched: 500.0, mismatched: 1000.0}
  - name: wrist_2_joint
    mode: position
    nominal: {motor_inertia: 0.05, motor_damping: 0.25, stiffness: 300.0, link_inertia: 0.25,
              link_damping: 0.05}
    observer: {bandwidth: 60.0}
    design: {decay_rate: 5.0, min_damping: 0.7, max_natural_frequency: 40.0}
    disturbance_bounds: {matched: 500.0, mismatched: 1000.0}
  - name: wrist_3_joint
    mode: position
    nominal: {motor_inertia: 0.05, motor_damping: 0.25, stiffness: 300.0, link_inertia: 0.02,
              link_damping: 0.05}
    observer: {bandwidth: 60.0}
    design: {decay_rate: 5.0, min_damping: 0.7, max_natural_frequency: 40.0}
    disturbance_bounds: {matched: 500.0, mismatched: 1000.0}
robot:
  urdf: package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf
  base_link: world        # the URDF's root: world_joint fixes base_link to it
  tip_link: tool0         # a massless frame link 0.0823 m out of wrist_3_link
  gravity: 9.81
  control:                # the arm-level law; synth designs its gains (design/arm/gains.py)
    mode: collocated
    min_damping: 0.015    # every mode of the coupled sampled loop, at every posture and delay
                          # and corner of actual.uncertainty (synth: 0.058 nominal, 0.018 at
                          # the corners: the base with the wrists' light links rings longest)
actual:                   # the simulated arm: the nominal values drawn within these (seeded)
  seed: 7
  uncertainty: {stiffness: 0.05, motor_inertia: 0.1, motor_damping: 0.2, link_damping: 0.3,
                link_mass: 0.1, link_inertia: 0.2}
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
    requirements:         # the arm's joints within 10 mrad after settling, payload included
      - {joint: shoulder_pan_joint, max_error: 0.01}
      - {joint: shoulder_lift_joint, max_error: 0.01}
      - {joint: elbow_joint, max_error: 0.01}
      - {joint: wrist_1_joint, max_error: 0.01}
      - {joint: wrist_2_joint, max_error: 0.01}
      - {joint: wrist_3_joint, max_error: 0.01}
