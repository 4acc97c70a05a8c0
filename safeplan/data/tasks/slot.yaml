# The demo's held box carried through a slot in a fence (slot.scene.yaml), tool
# pointing down, the box's long side across the slot: the slot is the box's length
# plus twice its swept margin on each side. The straight joint-space segment from
# start to goal swings the box into the fence beside the slot. Start and goal were
# found by numerical IK (the nominal box centred at [0.5, -0.2, 0.47] and
# [0.5, 0.2, 0.47], its long side along x, tool0 pointing down).
robot: {builtin: arm6}
scene: slot.scene.yaml
grasp:
  link: tool0
  object: {box: {size: [0.12, 0.08, 0.05]}}
  sensing: ../demo/contacts.json
  touching: [finger_left, finger_right]
start: [-0.3798, 0.4241, 1.0741, 0.0104, 1.6595, -0.4079]
goal: [0.3754, 0.421, 1.0782, 0.0186, 1.6469, 0.3478]
planner: RRTConnect
time_limit: 10
seed: 1
inflation: swept
