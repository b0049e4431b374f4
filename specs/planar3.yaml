seadesign: 1
name: planar3
description: >-
  Three-link planar arm in a vertical plane with an SEA at every joint (the paper's 3-DOF
  example, Fig. 2). Links 0.40/0.35/0.30 m, 2.0/1.5/1.0 kg; motors and springs of the size of
  the open SEA benchmark (gear 1:100), joint side. Nominal link inertias are mid-range values of
  the arm's inertia-matrix diagonal (shoulder 0.92-1.44, elbow 0.29-0.32, wrist 0.03 kg m^2
  without payload); everything else the controller meets is disturbance.
sample_time: 0.0005
joints:
  - name: shoulder
    mode: force          # the inner loop of the contact law; position scenarios: arm law
    nominal:
      motor_inertia: 2.78
      motor_damping: 15.0
      stiffness: 5000.0
      link_inertia: 1.1
      link_damping: 0.05
    observer:
      bandwidth: 120.0
    design:              # moderate region: delay margin ~1.6 ms leaves room for sampling and
      decay_rate: 15.0   # the differenced velocities (the bench spec's 400 rad/s does not)
      min_damping: 0.7
      max_natural_frequency: 100.0   # at 160 the shoulder's angle noise commanded 112 N m rms
    disturbance_bounds:              # (46 now) of its 150 N m
      matched: 2000.0
      mismatched: 8000.0
    torque_limit: 150.0
    force_regulariser:   # none: the ball's friction (mu 0.5) holds the tip; with it a virtual
      stiffness: 0.0     # spring only adds error (200 N m/rad: 1.8 / 10.5 N rms on the soft /
      damping: 0.0       # stiff ball, against 0.31 / 0.25 N without; engineering notes)
  - name: elbow
    mode: force          # the inner loop of the contact law; position scenarios: arm law
    nominal:
      motor_inertia: 1.5
      motor_damping: 8.0
      stiffness: 3000.0
      link_inertia: 0.3
      link_damping: 0.03
    observer:
      bandwidth: 120.0
    design:              # moderate region: delay margin ~1.6 ms leaves room for sampling and
      decay_rate: 15.0   # the differenced velocities (the bench spec's 400 rad/s does not)
      min_damping: 0.7
      max_natural_frequency: 160.0
    disturbance_bounds:
      matched: 1500.0
      mismatched: 4000.0
    torque_limit: 80.0
    force_regulariser:   # none: the ball's friction (mu 0.5) holds the tip; with it a virtual
      stiffness: 0.0     # spring only adds error (200 N m/rad: 1.8 / 10.5 N rms on the soft /
      damping: 0.0       # stiff ball, against 0.31 / 0.25 N without; engineering notes)
  - name: wrist
    mode: force          # the inner loop of the contact law; position scenarios: arm law
    nominal:
      motor_inertia: 0.8
      motor_damping: 4.0
      stiffness: 2000.0
      link_inertia: 0.03
      link_damping: 0.01
    observer:
      bandwidth: 120.0
    design:              # moderate region: delay margin ~1.6 ms leaves room for sampling and
      decay_rate: 15.0   # the differenced velocities (the bench spec's 400 rad/s does not)
      min_damping: 0.7
      max_natural_frequency: 160.0
    disturbance_bounds:
      matched: 1000.0
      mismatched: 1500.0
    torque_limit: 40.0
    force_regulariser:   # none: the ball's friction (mu 0.5) holds the tip; with it a virtual
      stiffness: 0.0     # spring only adds error (200 N m/rad: 1.8 / 10.5 N rms on the soft /
      damping: 0.0       # stiff ball, against 0.31 / 0.25 N without; engineering notes)
robot:                   # links 0.40/0.35/0.30 m, 2.0/1.5/1.0 kg, centres of mass at mid-length,
  urdf: robots/planar3.urdf   # joints about -y: the vertical x-z plane, where ball centres and
  base_link: base             # tip positions are [x, z]
  tip_link: tool
  gravity: 9.81
  tip_radius: 0.01
  control:               # arm-level: the decentralised law above diverges on this arm (each
    mode: collocated     # joint is designed for its own link inertia, the arm's spans 0.05-17x
                         # of it); position scenarios run the motor-side law of
                         # seadesign/design/arm/law.py, contact scenarios the force law
    motor_stiffness: 3.0 # motor PD 3 k at DC; these gains were set by hand for this arm
    damping: 0.69        # (leave any out and synth designs it: seadesign/design/arm/gains.py)
    integral_rate: 1.0
    payload_gain: 3.0
    lag_stiffness: 1.3   # motor PD 1.3 k above 2 rad/s, 3 k at DC: damps the ~20 rad/s mode of
    lag_frequency: 2.05  # spring and PD in series (0.045 -> 0.11) at +1.5 mrad payload error
    rayleigh_alpha: 24.5     # link damping alpha M0 + beta K through the motors: every coupled
    rayleigh_beta: 6.6e-4    # link mode >= 0.12 (alpha/(2w) + beta w/2; 0.003 at 630 rad/s without)
    min_damping: 0.1     # verify's coupled[...] requires every mode of the arm's loop >= 0.1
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
  seed: 1
  preview: 0.04          # the planner's trajectory 40 ms ahead: the arm law plans the torque
                         # through the limits over it (seadesign/design/arm/preview.py)
scenarios:
  - name: regulation     # the paper's Fig. 3: steps at every joint, payloads added at 3 s
    duration: 10.0
    settle: 1.0
    mode: position
    references:
      - {type: step, steps: [{time: 0.5, value: 0.6}, {time: 6.0, value: 0.2}], transition: 0.6}
      - {type: step, steps: [{time: 1.0, value: 0.8}, {time: 6.5, value: 0.4}], transition: 0.6}
      - {type: step, steps: [{time: 1.5, value: -0.6}, {time: 7.0, value: 0.3}], transition: 0.6}
    payloads:
      - {link: 1, position: 0.175, mass: 1.0, time: 3.0}   # between joints 2 and 3
      - {link: 2, position: 0.30, mass: 2.5, time: 3.0}    # at the tip
    requirements:        # what the paper's figures show: millimetre-class link errors, on
      # 95 % of the robots built from actual.uncertainty's batch (seadesign verify --sweep 200)
      - {joint: shoulder, max_error: 0.01, max_saturation_time: 0.0, min_yield: 0.95}
      - {joint: elbow, max_error: 0.01, max_saturation_time: 0.0, min_yield: 0.95}
      - {joint: wrist, max_error: 0.01, max_saturation_time: 0.2, min_yield: 0.95}
        # the clip time is the reference's and the preview's: near t = 7.2 s with the tip
        # payload the reference needs 41.4 N m of the wrist's 40 N m for 0.048 s (up to 45 N m
        # for 0.092 s on the batch), and the law clips by choice ahead of that excess (its lead,
        # a fifth of the excess) and through it: 0.095 s here, up to 0.164 s over 40 draws
  - name: tracking       # the paper's Fig. 4: sinusoids, payloads added at 3 s
    duration: 10.0
    settle: 1.0
    mode: position
    references:          # offset = amplitude and phase -pi/2: each starts at rest at 0
      - {type: sine, amplitude: 0.4, frequency: 0.4, offset: 0.4, phase: -1.5707963}
      - {type: sine, amplitude: 0.5, frequency: 0.5, offset: 0.5, phase: -1.5707963}
      - {type: sine, amplitude: 0.6, frequency: 0.6, offset: -0.6, phase: 1.5707963}
    payloads:
      - {link: 1, position: 0.175, mass: 1.0, time: 3.0}
      - {link: 2, position: 0.30, mass: 2.5, time: 3.0}
    requirements:        # what the paper's figures show: millimetre-class link errors
      - {joint: shoulder, max_error: 0.01, max_saturation_time: 0.0, min_yield: 0.95}
      - {joint: elbow, max_error: 0.01, max_saturation_time: 0.0, min_yield: 0.95}
      - {joint: wrist, max_error: 0.01, max_saturation_time: 0.0, min_yield: 0.95}
  - name: force_soft    # the paper's Fig. 5: force regulation against a soft ball
    duration: 10.0
    settle: 1.5
    mode: force
    initial: [-0.5, 1.2, 0.8]   # tip at (0.640, 0.333) m, touching the ball sideways
    references:          # J^T n f for a contact force f of 10 N, then 20 N, then 10 N
      - {type: step, relative: true, steps: [{time: 0.5, value: 3.774}, {time: 4.0, value: 7.548}, {time: 7.0, value: 3.774}], transition: 0.5}
      - {type: step, relative: true, steps: [{time: 0.5, value: 5.438}, {time: 4.0, value: 10.877}, {time: 7.0, value: 5.438}], transition: 0.5}
      - {type: step, relative: true, steps: [{time: 0.5, value: 3.0}, {time: 4.0, value: 6.0}, {time: 7.0, value: 3.0}], transition: 0.5}
    contact_force:       # the normal force those torques ask for, N (measured, not controlled)
      {type: step, relative: true, steps: [{time: 0.5, value: 10.0}, {time: 4.0, value: 20.0}, {time: 7.0, value: 10.0}], transition: 0.5}
    ball: {center: [0.58010, 0.33720], radius: 0.05, stiffness: 2000.0, damping: 20.0,
           friction: {coefficient: 0.5, slip_velocity: 0.01}}
  - name: force_stiff    # the paper's Fig. 6: force regulation against a stiff ball
    duration: 10.0
    settle: 1.5
    mode: force
    initial: [-0.5, 1.2, 0.8]   # tip at (0.640, 0.333) m, touching the ball sideways
    references:          # J^T n f for a contact force f of 10 N, then 20 N, then 10 N
      - {type: step, relative: true, steps: [{time: 0.5, value: 3.774}, {time: 4.0, value: 7.548}, {time: 7.0, value: 3.774}], transition: 0.5}
      - {type: step, relative: true, steps: [{time: 0.5, value: 5.438}, {time: 4.0, value: 10.877}, {time: 7.0, value: 5.438}], transition: 0.5}
      - {type: step, relative: true, steps: [{time: 0.5, value: 3.0}, {time: 4.0, value: 6.0}, {time: 7.0, value: 3.0}], transition: 0.5}
    contact_force:       # the normal force those torques ask for, N (measured, not controlled)
      {type: step, relative: true, steps: [{time: 0.5, value: 10.0}, {time: 4.0, value: 20.0}, {time: 7.0, value: 10.0}], transition: 0.5}
    ball: {center: [0.58010, 0.33720], radius: 0.05, stiffness: 50000.0, damping: 200.0,
           friction: {coefficient: 0.5, slip_velocity: 0.01}}
