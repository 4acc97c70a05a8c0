# The demo table with a low fence across its middle (two boards, 2 cm thick, 13 cm
# tall: their tops at z = 0.53 m) and a slot between them 0.1266 m wide: the held
# box's 0.12 m length plus twice its swept margin (1.65 mm) on each side, so the
# nominal box has 3.3 mm per side and the swept hull 1.65 mm. A ceiling 0.72 m above
# the floor, over the robot too, keeps the box from being lifted over the fence or
# carried round behind the robot.
frame: world
obstacles:
  - name: table
    box: {size: [0.60, 1.00, 0.40]}
    position: [0.65, 0.0, 0.20]
  - name: fence_near
    box: {size: [0.1867, 0.02, 0.13]}
    position: [0.34335, 0.0, 0.465]
  - name: fence_far
    box: {size: [0.3867, 0.02, 0.13]}
    position: [0.75665, 0.0, 0.465]
  - name: ceiling
    box: {size: [1.40, 1.00, 0.02]}
    position: [0.25, 0.0, 0.73]
