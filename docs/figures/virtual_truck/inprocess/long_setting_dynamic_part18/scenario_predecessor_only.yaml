name: virtual-truck-long_setting_dynamic_part18-predecessor_only
description: virtual CCC truck behind the OpenACC recording long_setting_dynamic_part18.csv (predecessor_only)
range_policy:
  v_max: 30.0
  h_st: 5.0
  h_go: 35.0
vehicles:
- kind: replay
  broadcasts: true
  name: 1:SMART_TARGET
  length: 3.983
  source:
    path: /work/shared/data/openacc/long_setting_dynamic_part18.csv
    vehicle: 1
    start: 0.0
- kind: replay
  broadcasts: true
  name: 2:MAZDA_3
  length: 3.281
  source:
    path: /work/shared/data/openacc/long_setting_dynamic_part18.csv
    vehicle: 2
    start: 0.0
- kind: replay
  broadcasts: true
  name: 3:TOYOTA_RAV4
  length: 4.581
  source:
    path: /work/shared/data/openacc/long_setting_dynamic_part18.csv
    vehicle: 3
    start: 0.0
- kind: replay
  broadcasts: true
  name: 4:AUDI_E_TRON
  length: 4.529
  source:
    path: /work/shared/data/openacc/long_setting_dynamic_part18.csv
    vehicle: 4
    start: 0.0
- kind: replay
  broadcasts: true
  name: 5:BMW_I3
  length: 4.462
  source:
    path: /work/shared/data/openacc/long_setting_dynamic_part18.csv
    vehicle: 5
    start: 0.0
- kind: replay
  broadcasts: true
  name: 6:MERCEDES_GLE450
  length: 4.605
  source:
    path: /work/shared/data/openacc/long_setting_dynamic_part18.csv
    vehicle: 6
    start: 0.0
- kind: replay
  broadcasts: true
  name: 7:JAGUAR_I_PACE
  length: 4.41
  source:
    path: /work/shared/data/openacc/long_setting_dynamic_part18.csv
    vehicle: 7
    start: 0.0
- kind: replay
  broadcasts: true
  name: 8:TESLA_MODELX
  length: 5.323
  source:
    path: /work/shared/data/openacc/long_setting_dynamic_part18.csv
    vehicle: 8
    start: 0.0
- kind: replay
  broadcasts: true
  name: 9:TESLA_MODEL3
  length: 4.54
  source:
    path: /work/shared/data/openacc/long_setting_dynamic_part18.csv
    vehicle: 9
    start: 0.0
- kind: replay
  broadcasts: true
  name: 10:TESLA_MODELS
  length: 4.8
  source:
    path: /work/shared/data/openacc/long_setting_dynamic_part18.csv
    vehicle: 10
    start: 0.0
- kind: truck
  length: 12.0
  links:
  - from: 9
    alpha: 0.4
    beta: 0.5
    delay: 0.3
channel:
  latency: 0.0
  jitter: 0.0
  loss: 0.0
  range: 1000.0
disturbances: false
duration: 249.8
seed: 1
planning:
  mode: configured
