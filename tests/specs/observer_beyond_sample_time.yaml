# A 500 Hz drive asked for an observer at 457 rad/s (issue 22): the sample time supports poles
# up to 250 rad/s (|pole| * sample_time <= 0.5). check and plain synth refuse it as bad input,
# naming the field; `synth --adjust` brings the observer within the rule and designs.
seadesign: 1
name: slow_drive
sample_time: 0.002
implementation:
  max_delay: 0.001           # the torque arrives within half a period
joints:
  - name: knee
    mode: position
    nominal:
      motor_inertia: 0.5
      motor_damping: 2.0
      stiffness: 1500.0
      link_inertia: 0.4
      link_damping: 0.02
    observer:
      bandwidth: 457.0
    design:
      decay_rate: 8.0
      min_damping: 0.7
      max_natural_frequency: 60.0
    disturbance_bounds:
      matched: 200.0
      mismatched: 200.0
