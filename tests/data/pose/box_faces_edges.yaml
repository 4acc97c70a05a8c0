space: se3
chart: local
object:
  box:
    size:
    - 0.12
    - 0.08
    - 0.05
features:
- kind: face
  model:
    normal:
    - -1.0
    - 0.0
    - 0.0
    offset: 0.06
  point:
  - 0.3607496725
  - 0.4366554159
  - 0.1376992578
  normal:
  - 0.8556252529
  - 0.3183377141
  - 0.4081256257
  bounds:
    offset: 0.001
    tilt: 0.0087266463
- kind: face
  model:
    normal:
    - 0.0
    - 0.0
    - -1.0
    offset: 0.025
  point:
  - 0.2886177615
  - 0.4098015557
  - 0.1247585117
  normal:
  - -0.295092004
  - -0.3715838045
  - 0.8802534779
  bounds:
    offset: 0.001
    tilt: 0.0087266463
- kind: face
  model:
    normal:
    - 0.0
    - -1.0
    - 0.0
    offset: 0.04
  point:
  - 0.3509631065
  - 0.3885153664
  - 0.0913751414
  normal:
  - 0.4317124443
  - -0.8747003186
  - -0.2202809978
  bounds:
    offset: 0.001
    tilt: 0.0087266463
- kind: face
  model:
    normal:
    - 1.0
    - 0.0
    - 0.0
    offset: 0.06
  point:
  - 0.2577293399
  - 0.3968494849
  - 0.0888594891
  normal:
  - -0.8526258738
  - -0.3091341902
  - -0.4212661531
  bounds:
    offset: 0.001
    tilt: 0.0087266463
- kind: face
  model:
    normal:
    - 0.0
    - 0.0
    - 1.0
    offset: 0.025
  point:
  - 0.3221296938
  - 0.3951707338
  - 0.0732667213
  normal:
  - 0.2908859973
  - 0.3756482653
  - -0.8799282456
  bounds:
    offset: 0.001
    tilt:
    - 0.0087266463
    - 0.0087266463
  tilt_axis:
  - 0.79066101
  - -0.6122541688
  - 0.0
- kind: face
  model:
    normal:
    - 0.0
    - 1.0
    - 0.0
    offset: 0.04
  point:
  - 0.3281636222
  - 0.4558243478
  - 0.1454592945
  normal:
  - -0.4268841396
  - 0.8776897865
  - 0.2177856056
  bounds:
    offset: 0.001
    tilt: 0.0087266463
- kind: edge
  model:
    point:
    - 0.0
    - -0.04
    - -0.025
    direction:
    - 1.0
    - 0.0
    - 0.0
  point:
  - 0.3597015629
  - 0.3818107304
  - 0.138167745
  direction:
  - -0.8557761014
  - -0.3165343434
  - -0.4092105495
  bounds:
    position: 0.001
    tilt: 0.0087266463
- kind: edge
  model:
    point:
    - 0.06
    - -0.04
    - 0.0
    direction:
    - 0.0
    - 0.0
    - 1.0
  point:
  - 0.2774769378
  - 0.3561272943
  - 0.0801799626
  direction:
  - 0.2911227036
  - 0.362327151
  - -0.8854188879
  bounds:
    position: 0.001
    tilt: 0.0087266463
