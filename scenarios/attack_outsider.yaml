# Issue 4: an outsider (no certificate of the scenario's CA) forges BSMs under vehicle 1's id from t = 8 s,
# showing it braking at -8 m/s^2. Signed network: the truck must ignore them (same trajectory as without).
name: attack-outsider
range_policy: {v_max: 30.0, h_st: 5.0, h_go: 35.0}
vehicles:
  - {length: 4.8, broadcasts: true, profile: {kind: sinusoid, mean: 18.0, amplitude: 2.0, omega: 0.6}}
  - {length: 4.5, broadcasts: true, links: [{from: 0, alpha: 0.5, beta: 0.7, delay: 0.8}]}
  - {length: 4.0, links: [{from: 1, alpha: 0.3, beta: 0.6, delay: 0.6}]}
  - {kind: truck, length: 12.0, links: [{from: 2, alpha: 0.3, beta: 0.5, delay: 0.5},
                                        {from: 1, alpha: 0.0, beta: 1.0, delay: 0.2},
                                        {from: 0, alpha: 0.2, beta: 0.2, delay: 0.2}]}
security: {sign: true, attackers: [{kind: outsider, impersonate: 1, start: 8.0, decel: 8.0}]}
duration: 25.0
seed: 3
