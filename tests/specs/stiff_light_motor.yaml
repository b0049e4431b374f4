# A generated spec (issue 22) whose design does not hold in the loop that runs and whose family
# holds nothing either: a stiff spring on a light motor in force mode, 500 Hz, one sample of
# delay. Slowing its region far enough makes the model ill-conditioned at the slowed natural
# frequency (a problem of the adjusted region, not of the spec's values): --adjust must end as
# a design failure (exit 1) naming what the closest member fails, not as bad input (exit 2).
seadesign: 1
name: stiff_light_motor
sample_time: 0.002
implementation:
  encoder_bits: 20
  max_delay: 0.002
  velocity: difference
joints:
- name: wrist
  mode: force
  nominal:
    motor_inertia: 0.01108
    motor_damping: 6.534
    stiffness: 11860.0
    link_inertia: 0.4338
    link_damping: 0.1543
  observer:
    bandwidth: 76.45
  design:
    decay_rate: 9.55
    min_damping: 0.83
    max_natural_frequency: 33.66
  disturbance_bounds:
    matched: 10.17
    mismatched: 2061.0
  torque_limit: 209.4
