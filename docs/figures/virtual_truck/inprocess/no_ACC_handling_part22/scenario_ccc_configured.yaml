name: virtual-truck-no_ACC_handling_part22-ccc_configured
description: virtual CCC truck behind the OpenACC recording no_ACC_handling_part22.csv (ccc_configured)
range_policy:
  v_max: 30.0
  h_st: 5.0
  h_go: 35.0
vehicles:
- kind: replay
  broadcasts: true
  name: 2:TESLA_MODELX
  length: 5.358
  source:
    path: /work/shared/data/openacc/no_ACC_handling_part22.csv
    vehicle: 2
    start: 0.0
- kind: replay
  broadcasts: true
  name: 3:TESLA_MODEL3
  length: 4.54
  source:
    path: /work/shared/data/openacc/no_ACC_handling_part22.csv
    vehicle: 3
    start: 0.0
- kind: replay
  broadcasts: true
  name: 4:TESLA_MODELS
  length: 4.833
  source:
    path: /work/shared/data/openacc/no_ACC_handling_part22.csv
    vehicle: 4
    start: 0.0
- kind: replay
  broadcasts: true
  name: 5:MERCEDES_GLE450
  length: 4.935
  source:
    path: /work/shared/data/openacc/no_ACC_handling_part22.csv
    vehicle: 5
    start: 0.0
- kind: replay
  broadcasts: true
  name: 6:JAGUAR_I_PACE
  length: 4.41
  source:
    path: /work/shared/data/openacc/no_ACC_handling_part22.csv
    vehicle: 6
    start: 0.0
- kind: replay
  broadcasts: true
  name: 7:BMW_I3
  length: 4.337
  source:
    path: /work/shared/data/openacc/no_ACC_handling_part22.csv
    vehicle: 7
    start: 0.0
- kind: replay
  broadcasts: true
  name: 8:AUDI_E_TRON
  length: 4.8
  source:
    path: /work/shared/data/openacc/no_ACC_handling_part22.csv
    vehicle: 8
    start: 0.0
- kind: replay
  broadcasts: true
  name: 10:MAZDA_3
  length: 4.478
  source:
    path: /work/shared/data/openacc/no_ACC_handling_part22.csv
    vehicle: 10
    start: 0.0
- kind: replay
  broadcasts: true
  name: 11:AUDI_A4
  length: 4.8
  source:
    path: /work/shared/data/openacc/no_ACC_handling_part22.csv
    vehicle: 11
    start: 0.0
- kind: truck
  length: 12.0
  links:
  - from: 8
    alpha: 0.4
    beta: 0.2
    delay: 0.3
  - from: 7
    alpha: 0.0
    beta: 0.4
    delay: 0.2
  - from: 6
    alpha: 0.0
    beta: 0.4
    delay: 0.2
channel:
  latency: 0.0
  jitter: 0.0
  loss: 0.0
  range: 1000.0
disturbances: false
duration: 319.9
seed: 1
planning:
  mode: configured
