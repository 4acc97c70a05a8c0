# Harder variant of the demo: the same held box (six noisy contacts) carried from above
# the table into a narrower, lower shelf (narrow_shelf.scene.yaml). The goal was found by
# numerical IK (tool0 at [0, 0.66, 0.585], pointing into the shelf) and kept for its
# clearance under every inflation mode; the start is the demo's.
robot: {builtin: arm6}
scene: narrow_shelf.scene.yaml
grasp:
  link: tool0
  object: {box: {size: [0.12, 0.08, 0.05]}}
  sensing: ../demo/contacts.json
  touching: [finger_left, finger_right]
start: [-0.549, -0.064, 1.642, 1.59, 0.531, 1.93]
goal: [1.571, 0.256, 1.449, 0.0, -0.134, 1.552]
planner: RRTConnect
time_limit: 10
seed: 1
inflation: swept
