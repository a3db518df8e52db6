# Issue 4: the vehicle right ahead of the truck brakes at -6 m/s^2 from 25 m/s to a stop (t = 20 s .. 24.2 s).
# With V2V: the truck also hears the braking vehicle's BSMs (beta link, 0.2 s); the safety guard must stop it.
name: emergency-brake-v2v
range_policy: {v_max: 30.0, h_st: 5.0, h_go: 35.0}
vehicles:
  - {length: 4.8, broadcasts: true, profile: {kind: steps, times: [0.0, 20.0, 24.1666667], speeds: [25.0, 25.0, 0.0]}}
  - {kind: truck, length: 12.0, links: [{from: 0, alpha: 0.3, beta: 0.5, delay: 0.5},
                                       {from: 0, via: v2v, alpha: 0.0, beta: 0.5, delay: 0.2}]}
duration: 40.0
seed: 1
