# Fault-injection cruise (docs/faults.md): the chapter-4 network's links on a head that cruises at 22 m/s and
# then pulls slowly away (22 -> 24 m/s over 40 s, 0.05 m/s^2), so the gap ahead of the truck opens: nothing
# ahead asks the truck to brake, and any hard braking in a fault run is the truck software's own doing.
name: cruise-opening-gap
range_policy: {v_max: 30.0, h_st: 5.0, h_go: 35.0}
vehicles:
  - {length: 4.8, broadcasts: true, profile: {kind: steps, times: [0.0, 5.0, 45.0], speeds: [22.0, 22.0, 24.0]}}
  - {length: 4.5, broadcasts: true, links: [{from: 0, alpha: 0.5, beta: 0.7, delay: 0.8}],
     range_policy: {v_max: 30.0, h_st: 3.0, h_go: 40.0}}
  - {length: 4.5, links: [{from: 1, alpha: 0.5, beta: 0.7, delay: 0.8}],
     range_policy: {v_max: 30.0, h_st: 3.0, h_go: 40.0}}
  - {kind: truck, length: 16.5, links: [{from: 2, alpha: 0.3, beta: 0.5, delay: 0.5},
                                        {from: 1, alpha: 0.0, beta: 1.0, delay: 0.2},
                                        {from: 0, alpha: 0.2, beta: 0.2, delay: 0.2}]}
channel: {latency: 0.0, jitter: 0.0, loss: 0.0, range: 1000.0}
disturbances: true
duration: 40.0
seed: 1
