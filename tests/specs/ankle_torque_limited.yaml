# An ankle SEA on a 1 kHz drive with a 60 N m torque limit and 20-bit encoders (issue 22):
# the region and observer it asks for do not hold in the loop that runs (one sample of delay,
# differenced velocities), and the largest common scale of region and observer that holds
# commands 23 N m rms of torque from the encoders' quantisation alone (3 sigma over the limit:
# the drive saturates on noise and limit-cycles). `seadesign synth --adjust` must find a
# slower design that meets the sampled certificate, the torque limit and the noise at once.
seadesign: 1
name: ankle_sea
sample_time: 0.001
implementation:
  encoder_bits: 20
joints:
  - name: ankle
    mode: position
    nominal:
      motor_inertia: 0.7       # kg m^2, reflected through the gearbox
      motor_damping: 0.8       # N m s/rad
      stiffness: 300.0         # N m/rad
      link_inertia: 0.5        # kg m^2
      link_damping: 0.05       # N m s/rad
    observer:
      bandwidth: 200.0         # rad/s
    design:
      decay_rate: 20.0
      min_damping: 0.7
      max_natural_frequency: 300.0
    disturbance_bounds:
      matched: 500.0
      mismatched: 500.0
    torque_limit: 60.0
