# Motif M3 (Fig. 2.5c, 2.9): two human vehicles, CCC vehicle 3 with a V2V link to 0 (sigma = 0.2 s)
range_policy: {v_max: 30, h_st: 5, h_go: 35}
h_star: 20
vehicles:
  - {kind: head}
  - {kind: human, links: [{from: 0, alpha: 0.6, beta: 0.7, delay: 0.5}]}
  - {kind: human, links: [{from: 1, alpha: 0.6, beta: 0.7, delay: 0.5}]}
  - kind: ccc
    links:
      - {from: 2, alpha: 0.6, beta: 0.7, delay: 0.5}
      - {from: 0, alpha: 1.7, beta: 1.3, delay: 0.2}
