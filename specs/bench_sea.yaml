seadesign: 1                 # spec format version
name: bench_sea              # becomes the C prefix later: a valid C identifier
sample_time: 0.0005          # controller period [s]
joints:
  - name: joint1
    mode: position           # position | force
    nominal:                 # design model, joint side of any gearing (Eq. 2)
      motor_inertia: 2.78    # J_n  [kg m^2]
      motor_damping: 15.0    # b_Jn [N m s/rad]
      stiffness: 5000.0      # k_n  [N m/rad]
      link_inertia: 0.07     # m_n  [kg m^2]
      link_damping: 0.005    # b_mn [N m s/rad]
    observer:
      bandwidth: 150.0       # g [rad/s], error polynomial (s+g)^3
    design:
      decay_rate: 30.0               # every closed-loop pole has Re <= -30 rad/s
      min_damping: 0.7
      max_natural_frequency: 200.0   # rad/s (400 with g = 300 diverges at a quarter sample of
                                     # delay; synth's diagnosis named 200 / 150 as what holds)
    disturbance_bounds:      # sup of the third time derivative of each disturbance [N m/s^3]
      matched: 1000.0
      mismatched: 1000.0
