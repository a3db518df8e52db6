# Motif M1 (Fig. 2.5a): one CCC-assisted follower, delay xi = 0.2 s (Fig. 2.6)
range_policy: {v_max: 30, h_st: 5, h_go: 35}
h_star: 20
vehicles:
  - {kind: head}
  - {kind: ccc, links: [{from: 0, alpha: 0.6, beta: 0.7, delay: 0.2}]}
