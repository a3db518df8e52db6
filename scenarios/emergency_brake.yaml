# Issue 4: the vehicle right ahead of the truck brakes at -6 m/s^2 from 25 m/s to a stop (t = 20 s .. 24.2 s).
# The truck keeps the uniform-flow gap at 25 m/s (28 m) and has radar only; the safety guard must stop it.
name: emergency-brake
range_policy: {v_max: 30.0, h_st: 5.0, h_go: 35.0}
vehicles:
  - {length: 4.8, broadcasts: true, profile: {kind: steps, times: [0.0, 20.0, 24.1666667], speeds: [25.0, 25.0, 0.0]}}
  - {kind: truck, length: 12.0, links: [{from: 0, alpha: 0.3, beta: 0.5, delay: 0.5}]}
duration: 40.0
seed: 1
