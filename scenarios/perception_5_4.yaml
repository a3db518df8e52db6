# Section 5.4 of the dissertation through the graph (issue 9): vehicle 0 on a recorded leader profile (the
# OpenACC handling file's leader: starts from rest, 0-14.6 m/s), vehicles 1-3 human drivers with the listed
# gains, range policies, delays and lengths, initial gaps 1200, 26, 35, 30 m, all at rest. The relative-speed
# term of a human acts only within 150 m (sensing_range; (5.36) as printed reacts 1200 m ahead). The CCC
# truck 4 has radar on 3 and lets perception choose which BSM fills its link of length 4 (the head).
name: perception-5.4
range_policy: {v_max: 30.0, h_st: 5.0, h_go: 40.0}
planning: {mode: perception}
perception: {method: paper}     # Fig. 5.5 is the dissertation's detector and estimator
vehicles:
  - {length: 4.8, broadcasts: true,
     profile: {kind: csv, path: ../bags/profiles/openacc_handling22_leader.csv, column: speed, time_column: time}}
  - {length: 5.5, initial_gap: 1200.0, initial_speed: 0.0, sensing_range: 150.0,
     links: [{from: 0, alpha: 0.4, beta: 0.6, delay: 0.1}], range_policy: {v_max: 30.0, h_st: 5.0, h_go: 43.0}}
  - {length: 3.6, initial_gap: 26.0, initial_speed: 0.0, sensing_range: 150.0,
     links: [{from: 1, alpha: 0.4, beta: 0.5, delay: 0.2}], range_policy: {v_max: 32.0, h_st: 3.0, h_go: 45.0}}
  - {length: 4.6, initial_gap: 35.0, initial_speed: 0.0, sensing_range: 150.0,
     links: [{from: 2, alpha: 0.5, beta: 0.6, delay: 0.1}], range_policy: {v_max: 31.0, h_st: 4.0, h_go: 35.0}}
  - {kind: truck, length: 12.0, initial_gap: 30.0, initial_speed: 0.0,
     links: [{from: 3, alpha: 0.5, beta: 0.6, delay: 0.1}, {from: 0, alpha: 0.1, beta: 0.2, delay: 0.3}]}
duration: 250.0
seed: 1
