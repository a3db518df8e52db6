# Three CCC trucks in one chain (the many-trucks graph): the chapter-4 head profile and human drivers (2.8),
# each truck with radar on its predecessor and V2V links to the broadcasters ahead of it — the truck ahead
# among them (a CCC truck broadcasts). Vehicle indices: 0 head, 1 human (broadcasts), 2 truck, 3 human,
# 4 truck, 5 human, 6 truck.
name: three-trucks
range_policy: {v_max: 30.0, h_st: 5.0, h_go: 35.0}
vehicles:
  - {length: 4.8, broadcasts: true,
     profile: {kind: csv, path: ../bags/profiles/road_8vehicles_1_leader.csv, column: speed, time_column: time}}
  - {length: 4.5, broadcasts: true,
     links: [{from: 0, alpha: 0.5, beta: 0.7, delay: 0.8}],
     range_policy: {v_max: 30.0, h_st: 3.0, h_go: 40.0}}
  - {kind: truck, length: 12.0,
     links: [{from: 1, alpha: 0.3, beta: 0.5, delay: 0.5},
             {from: 0, alpha: 0.2, beta: 0.2, delay: 0.2}]}
  - {length: 4.0, links: [{from: 2, alpha: 0.3, beta: 0.6, delay: 0.6}],
     range_policy: {v_max: 32.0, h_st: 4.0, h_go: 38.0}}
  - {kind: truck, length: 12.0,
     links: [{from: 3, alpha: 0.3, beta: 0.5, delay: 0.5},
             {from: 2, alpha: 0.0, beta: 1.0, delay: 0.2}]}
  - {length: 4.5, links: [{from: 4, alpha: 0.4, beta: 0.5, delay: 0.7}],
     range_policy: {v_max: 30.0, h_st: 4.0, h_go: 36.0}}
  - {kind: truck, length: 12.0,
     links: [{from: 5, alpha: 0.3, beta: 0.5, delay: 0.5},
             {from: 4, alpha: 0.0, beta: 1.0, delay: 0.2}]}
channel: {latency: 0.0, jitter: 0.0, loss: 0.0, range: 1000.0}
disturbances: true
duration: 120.0
seed: 1
