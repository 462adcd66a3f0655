# The paper's published numbers, kept as data for side-by-side plots (g2p.figures).
# Each block states its units; the figures convert everything to rad before plotting.
physical:
  units: deg
  # Paper fig. 6: error of the physical leg per cycle period (one value per period).
  cycle_period:
    period: [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0]   # s
    open: [22.64, 13.89, 18.26, 23.20, 23.17, 21.56, 21.61, 22.15, 18.66, 18.30]
    closed: [17.11, 11.91, 10.31, 10.11, 9.71, 9.22, 9.21, 9.50, 9.37, 9.74]
  # Paper fig. 3: mean and sd of the error across trials, per experiment (conf/experiment names).
  mean_sd:
    open:
      cyclical: [20.34, 3.00]
      point_to_point: [21.15, 3.44]
      cycle_period: [21.24, 4.44]
    closed:
      cyclical: [10.62, 2.42]
      point_to_point: [10.58, 1.41]
      cycle_period: [11.52, 3.00]
simulation:
  units: rad
  # The authors' own 50-trial simulation results (the numbers behind the paper's fig. 3), as
  # means over trials; cycle_period is the mean over its 50 periods.
  approximate: false
  mean:
    open: {cyclical: 0.373, point_to_point: 0.446, gantry: 0.376, cycle_period: 0.340}
    closed: {cyclical: 0.099, point_to_point: 0.192, gantry: 0.131, cycle_period: 0.146}
