name: virtual-truck-medium_setting_dynamic_part8-ccc_designed
description: virtual CCC truck behind the OpenACC recording medium_setting_dynamic_part8.csv (ccc_designed)
range_policy:
  v_max: 30.0
  h_st: 5.0
  h_go: 35.0
vehicles:
- kind: replay
  broadcasts: true
  name: 1:SMART_TARGET
  length: 4.115
  source:
    path: /work/shared/data/openacc/medium_setting_dynamic_part8.csv
    vehicle: 1
    start: 0.0
- kind: replay
  broadcasts: true
  name: 2:MERCEDES_GLE450
  length: 3.438
  source:
    path: /work/shared/data/openacc/medium_setting_dynamic_part8.csv
    vehicle: 2
    start: 0.0
- kind: replay
  broadcasts: true
  name: 3:TESLA_MODELX
  length: 5.051
  source:
    path: /work/shared/data/openacc/medium_setting_dynamic_part8.csv
    vehicle: 3
    start: 0.0
- kind: replay
  broadcasts: true
  name: 4:TESLA_MODELS
  length: 4.696
  source:
    path: /work/shared/data/openacc/medium_setting_dynamic_part8.csv
    vehicle: 4
    start: 0.0
- kind: replay
  broadcasts: true
  name: 5:AUDI_E_TRON
  length: 4.8
  source:
    path: /work/shared/data/openacc/medium_setting_dynamic_part8.csv
    vehicle: 5
    start: 0.0
- kind: truck
  length: 12.0
  links:
  - from: 4
    alpha: 0.4
    beta: 0.2
    delay: 0.3
  - from: 3
    alpha: 0.0
    beta: 0.4
    delay: 0.2
  - from: 2
    alpha: 0.0
    beta: 0.4
    delay: 0.2
channel:
  latency: 0.0
  jitter: 0.0
  loss: 0.0
  range: 1000.0
disturbances: false
duration: 444.7
seed: 1
planning:
  mode: perception
  gains: designed
  predecessor_only:
    alpha: 0.4
    beta: 0.5
