# Union M2 U M3 (Fig. 2.10f, 2.11 second row): CCC vehicle 3 uses vehicles 2, 1 (alpha2 = 0, beta2 = 0.8) and 0
range_policy: {v_max: 30, h_st: 5, h_go: 35}
h_star: 20
vehicles:
  - {kind: head}
  - {kind: human, links: [{from: 0, alpha: 0.6, beta: 0.7, delay: 0.5}]}
  - {kind: human, links: [{from: 1, alpha: 0.6, beta: 0.7, delay: 0.5}]}
  - kind: ccc
    links:
      - {from: 2, alpha: 0.6, beta: 0.7, delay: 0.5}
      - {from: 1, alpha: 0.0, beta: 0.8, delay: 0.2}
      - {from: 0, alpha: 0.5, beta: 0.5, delay: 0.2}
