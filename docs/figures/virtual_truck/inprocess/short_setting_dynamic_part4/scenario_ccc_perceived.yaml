name: virtual-truck-short_setting_dynamic_part4-ccc_perceived
description: virtual CCC truck behind the OpenACC recording short_setting_dynamic_part4.csv (ccc_perceived)
range_policy:
  v_max: 30.0
  h_st: 5.0
  h_go: 35.0
vehicles:
- kind: replay
  broadcasts: true
  name: 1:SMART_TARGET
  length: 4.06
  source:
    path: /work/shared/data/openacc/short_setting_dynamic_part4.csv
    vehicle: 1
    start: 0.0
- kind: replay
  broadcasts: true
  name: 2:MERCEDES_GLE450
  length: 3.438
  source:
    path: /work/shared/data/openacc/short_setting_dynamic_part4.csv
    vehicle: 2
    start: 0.0
- kind: replay
  broadcasts: true
  name: 3:JAGUAR_I_PACE
  length: 4.41
  source:
    path: /work/shared/data/openacc/short_setting_dynamic_part4.csv
    vehicle: 3
    start: 0.0
- kind: replay
  broadcasts: true
  name: 4:BMW_I3
  length: 4.337
  source:
    path: /work/shared/data/openacc/short_setting_dynamic_part4.csv
    vehicle: 4
    start: 0.0
- kind: replay
  broadcasts: true
  name: 5:TESLA_MODELX
  length: 4.985
  source:
    path: /work/shared/data/openacc/short_setting_dynamic_part4.csv
    vehicle: 5
    start: 0.0
- kind: replay
  broadcasts: true
  name: 6:TESLA_MODEL3
  length: 4.54
  source:
    path: /work/shared/data/openacc/short_setting_dynamic_part4.csv
    vehicle: 6
    start: 0.0
- kind: replay
  broadcasts: true
  name: 7:TESLA_MODELS
  length: 4.833
  source:
    path: /work/shared/data/openacc/short_setting_dynamic_part4.csv
    vehicle: 7
    start: 0.0
- kind: replay
  broadcasts: true
  name: 8:AUDI_E_TRON
  length: 4.829
  source:
    path: /work/shared/data/openacc/short_setting_dynamic_part4.csv
    vehicle: 8
    start: 0.0
- kind: replay
  broadcasts: true
  name: 9:TOYOTA_RAV4
  length: 5.031
  source:
    path: /work/shared/data/openacc/short_setting_dynamic_part4.csv
    vehicle: 9
    start: 0.0
- kind: replay
  broadcasts: true
  name: 10:MAZDA_3
  length: 4.478
  source:
    path: /work/shared/data/openacc/short_setting_dynamic_part4.csv
    vehicle: 10
    start: 0.0
- kind: replay
  broadcasts: true
  name: 11:AUDI_A4
  length: 4.8
  source:
    path: /work/shared/data/openacc/short_setting_dynamic_part4.csv
    vehicle: 11
    start: 0.0
- kind: truck
  length: 12.0
  links:
  - from: 10
    alpha: 0.4
    beta: 0.2
    delay: 0.3
  - from: 9
    alpha: 0.0
    beta: 0.4
    delay: 0.2
  - from: 8
    alpha: 0.0
    beta: 0.4
    delay: 0.2
channel:
  latency: 0.0
  jitter: 0.0
  loss: 0.0
  range: 1000.0
disturbances: false
duration: 224.8
seed: 1
planning:
  mode: perception
