# Intersection M2 n M2 (Fig. 2.10h, 2.12b): CCC vehicles 2 and 3 each link two vehicles ahead (sigma = 0.2 s)
range_policy: {v_max: 30, h_st: 5, h_go: 35}
h_star: 20
vehicles:
  - {kind: head}
  - {kind: human, links: [{from: 0, alpha: 0.6, beta: 0.7, delay: 0.5}]}
  - {kind: ccc, links: [{from: 1, alpha: 0.6, beta: 0.7, delay: 0.5}, {from: 0, alpha: 0.0, beta: 0.8, delay: 0.2}]}
  - {kind: truck, links: [{from: 2, alpha: 0.6, beta: 0.7, delay: 0.5}, {from: 1, alpha: 0.0, beta: 0.8, delay: 0.2}]}
