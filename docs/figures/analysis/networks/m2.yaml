# Motif M2 (Fig. 2.5b, 2.8): human vehicle 1 (tau = 0.5 s), CCC vehicle 2 with a V2V link to 0 (sigma = 0.2 s)
range_policy: {v_max: 30, h_st: 5, h_go: 35}
h_star: 20
vehicles:
  - {kind: head}
  - {kind: human, links: [{from: 0, alpha: 0.6, beta: 0.7, delay: 0.5}]}
  - kind: ccc
    links:
      - {from: 1, alpha: 0.6, beta: 0.7, delay: 0.5}
      - {from: 0, alpha: 0.0, beta: 0.8, delay: 0.2}
