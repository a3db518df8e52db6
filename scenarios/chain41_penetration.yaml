# The 41-vehicle chain of the dissertation's nonlinear study (section 3.4, Fig. 3.4): the head on
# v* + 6 cos(0.18 t) (v* = 22.5 m/s) and 40 human drivers (2.8), alpha 0.3, beta 0.5 1/s, reaction delay 0.5 s,
# 4.5 m long, starting at gap 21 m and 25 m/s. Every car has a V2V radio (broadcasts), as in Fig. 3.4; none of
# them uses it. All human, the chain ends in stop-and-go and collides (amplification 3.74 at vehicle 40).
# `ccc study penetration` makes some of the followers CCC trucks (ccc_studies/penetration.py says which and
# with which links).
name: chain41_penetration
range_policy: {v_max: 30.0, h_st: 5.0, h_go: 35.0}
h_star: 25.0
vehicles:
  - {kind: head, length: 4.5, broadcasts: true,
     profile: {kind: sinusoid, mean: 22.5, amplitude: 6.0, omega: 0.18, start: 0.0}}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 0, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 1, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 2, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 3, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 4, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 5, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 6, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 7, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 8, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 9, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 10, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 11, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 12, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 13, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 14, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 15, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 16, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 17, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 18, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 19, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 20, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 21, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 22, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 23, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 24, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 25, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 26, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 27, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 28, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 29, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 30, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 31, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 32, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 33, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 34, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 35, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 36, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 37, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 38, alpha: 0.3, beta: 0.5, delay: 0.5}]}
  - {length: 4.5, broadcasts: true, initial_gap: 21.0, initial_speed: 25.0, links: [{from: 39, alpha: 0.3, beta: 0.5, delay: 0.5}]}
channel: {latency: 0.0, jitter: 0.0, loss: 0.0, range: 1000.0}
disturbances: false
duration: 200.0
seed: 1
