# Issue 4: an insider holding vehicle 1's valid certificate adds implausible BSMs (40 m ahead of it,
# stopped, -10 m/s^2) to its stream from t = 8 s: validation must keep them out of the law.
name: attack-insider
range_policy: {v_max: 30.0, h_st: 5.0, h_go: 35.0}
vehicles:
  - {length: 4.8, broadcasts: true, profile: {kind: sinusoid, mean: 18.0, amplitude: 2.0, omega: 0.6}}
  - {length: 4.5, broadcasts: true, links: [{from: 0, alpha: 0.5, beta: 0.7, delay: 0.8}]}
  - {length: 4.0, links: [{from: 1, alpha: 0.3, beta: 0.6, delay: 0.6}]}
  - {kind: truck, length: 12.0, links: [{from: 2, alpha: 0.3, beta: 0.5, delay: 0.5},
                                        {from: 1, alpha: 0.0, beta: 1.0, delay: 0.2},
                                        {from: 0, alpha: 0.2, beta: 0.2, delay: 0.2}]}
security: {sign: true, attackers: [{kind: insider, impersonate: 1, start: 8.0, decel: 8.0}]}
duration: 25.0
seed: 3
