# The chapter-4 network of Fig. 4.1 (dissertation section 4.2): head vehicle 0 on a recorded leader profile,
# human drivers 1 and 2 (2.8) with the section-4.2 parameters, and the CCC truck 3 (plant 4.2, Appendix B)
# hearing BSMs from 0 and 1 (information delay 0.2 s) and radar on 2 (the driver's reaction delay 0.5 s).
name: chapter4-fig4.1
range_policy: {v_max: 30.0, h_st: 5.0, h_go: 35.0}
vehicles:
  - {length: 4.8, broadcasts: true,
     profile: {kind: csv, path: ../bags/profiles/road_8vehicles_1_leader.csv, column: speed, time_column: time}}
  - {length: 4.5, broadcasts: true,
     links: [{from: 0, alpha: 0.5, beta: 0.7, delay: 0.8}],
     range_policy: {v_max: 30.0, h_st: 3.0, h_go: 40.0}}
  - {length: 4.0, broadcasts: false,
     links: [{from: 1, alpha: 0.3, beta: 0.6, delay: 0.6}],
     range_policy: {v_max: 32.0, h_st: 4.0, h_go: 38.0}}
  - {kind: truck, length: 12.0,
     links: [{from: 2, alpha: 0.3, beta: 0.5, delay: 0.5},
             {from: 1, alpha: 0.0, beta: 1.0, delay: 0.2},
             {from: 0, alpha: 0.2, beta: 0.2, delay: 0.2}]}
channel: {latency: 0.0, jitter: 0.0, loss: 0.0, range: 1000.0}
disturbances: true
duration: 300.0
seed: 1
