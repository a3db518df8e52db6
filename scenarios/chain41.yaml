# A 41-vehicle chain for the degraded-V2V study (issue 4): 39 human drivers (2.8) with alpha = 0.6,
# beta = 0.9, reaction delay 0.3 s (they amplify the recorded leader's waves about 2x over the chain without
# colliding); every 5th broadcasts, plus 37 and 38. The CCC truck 40 hears 37 and 38 and has radar on 39.
name: chain41
range_policy: {v_max: 30.0, h_st: 5.0, h_go: 35.0}
vehicles:
- length: 4.8
  broadcasts: true
  profile: {kind: csv, path: ../bags/profiles/road_8vehicles_1_leader.csv, column: speed, time_column: time}
- length: 4.5
  links:
  - {from: 0, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: false
- length: 4.5
  links:
  - {from: 1, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: false
- length: 4.5
  links:
  - {from: 2, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: false
- length: 4.5
  links:
  - {from: 3, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: false
- length: 4.5
  links:
  - {from: 4, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: true
- length: 4.5
  links:
  - {from: 5, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: false
- length: 4.5
  links:
  - {from: 6, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: false
- length: 4.5
  links:
  - {from: 7, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: false
- length: 4.5
  links:
  - {from: 8, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: false
- length: 4.5
  links:
  - {from: 9, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: true
- length: 4.5
  links:
  - {from: 10, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: false
- length: 4.5
  links:
  - {from: 11, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: false
- length: 4.5
  links:
  - {from: 12, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: false
- length: 4.5
  links:
  - {from: 13, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: false
- length: 4.5
  links:
  - {from: 14, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: true
- length: 4.5
  links:
  - {from: 15, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: false
- length: 4.5
  links:
  - {from: 16, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: false
- length: 4.5
  links:
  - {from: 17, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: false
- length: 4.5
  links:
  - {from: 18, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: false
- length: 4.5
  links:
  - {from: 19, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: true
- length: 4.5
  links:
  - {from: 20, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: false
- length: 4.5
  links:
  - {from: 21, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: false
- length: 4.5
  links:
  - {from: 22, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: false
- length: 4.5
  links:
  - {from: 23, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: false
- length: 4.5
  links:
  - {from: 24, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: true
- length: 4.5
  links:
  - {from: 25, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: false
- length: 4.5
  links:
  - {from: 26, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: false
- length: 4.5
  links:
  - {from: 27, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: false
- length: 4.5
  links:
  - {from: 28, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: false
- length: 4.5
  links:
  - {from: 29, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: true
- length: 4.5
  links:
  - {from: 30, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: false
- length: 4.5
  links:
  - {from: 31, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: false
- length: 4.5
  links:
  - {from: 32, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: false
- length: 4.5
  links:
  - {from: 33, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: false
- length: 4.5
  links:
  - {from: 34, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: true
- length: 4.5
  links:
  - {from: 35, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: false
- length: 4.5
  links:
  - {from: 36, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: true
- length: 4.5
  links:
  - {from: 37, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: true
- length: 4.5
  links:
  - {from: 38, alpha: 0.6, beta: 0.9, delay: 0.3}
  broadcasts: false
- kind: truck
  length: 12.0
  links:
  - {from: 39, alpha: 0.3, beta: 0.5, delay: 0.5}
  - {from: 38, alpha: 0.0, beta: 1.0, delay: 0.2}
  - {from: 37, alpha: 0.2, beta: 0.2, delay: 0.2}
disturbances: true
duration: 300.0
seed: 1
