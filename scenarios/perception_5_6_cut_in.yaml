# Fig. 5.6 of the dissertation through the graph (issue 9): the section 5.4 chain of perception_5_4.yaml, but
# vehicle 1 drives in the next lane at first: 0, 2, 3 and the CCC truck start at rest with gaps 26, 35, 30 m
# behind 0, so the head's BSMs reach the truck over 3 vehicles. Vehicle 2 brakes at -0.4 m/s^2 from 64 s to
# 70 s, and at 70 s vehicle 1 cuts in at 15 m/s in the middle of the gap 0->2: the link from the head grows
# to 4. Perception should drop the head's indicator at the cut-in and re-size the link (3 -> 4); the truck has
# V2V slots for both lengths (links from 1 and 0: n = 3 and 4), and planning moves the head from one to the other.
name: perception-5.6-cut-in
range_policy: {v_max: 30.0, h_st: 5.0, h_go: 40.0}
planning: {mode: perception}
perception: {method: paper}     # Fig. 5.6 is the dissertation's detector and estimator
vehicles:
  - {length: 4.8, broadcasts: true,
     profile: {kind: csv, path: ../bags/profiles/openacc_handling22_leader.csv, column: speed, time_column: time}}
  - {length: 5.5, sensing_range: 150.0, cut_in: {time: 70.0, speed: 15.0},
     links: [{from: 0, alpha: 0.4, beta: 0.6, delay: 0.1}], range_policy: {v_max: 30.0, h_st: 5.0, h_go: 43.0}}
  - {length: 3.6, initial_gap: 26.0, initial_speed: 0.0, sensing_range: 150.0,
     maneuvers: [{start: 64.0, end: 70.0, accel: -0.4}],
     links: [{from: 1, alpha: 0.4, beta: 0.5, delay: 0.2}], range_policy: {v_max: 32.0, h_st: 3.0, h_go: 45.0}}
  - {length: 4.6, initial_gap: 35.0, initial_speed: 0.0, sensing_range: 150.0,
     links: [{from: 2, alpha: 0.5, beta: 0.6, delay: 0.1}], range_policy: {v_max: 31.0, h_st: 4.0, h_go: 35.0}}
  - {kind: truck, length: 12.0, initial_gap: 30.0, initial_speed: 0.0,
     links: [{from: 3, alpha: 0.5, beta: 0.6, delay: 0.1}, {from: 1, alpha: 0.1, beta: 0.2, delay: 0.3},
             {from: 0, alpha: 0.1, beta: 0.2, delay: 0.3}]}
duration: 250.0
seed: 1
