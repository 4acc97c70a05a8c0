# The demo's held box moved across the table over a thin divider (divider.scene.yaml):
# the straight joint-space segment from start to goal passes through the divider.
# Start and goal were found by numerical IK (tool0 at [0.5, -0.25, 0.5] and
# [0.5, 0.25, 0.5], pointing along +x, 0.1 m above the table top).
robot: {builtin: arm6}
scene: divider.scene.yaml
grasp:
  link: tool0
  object: {box: {size: [0.12, 0.08, 0.05]}}
  sensing: ../demo/contacts.json
  touching: [finger_left, finger_right]
start: [-0.656, 0.11, 1.84, 2.019, 0.743, 1.045]
goal: [0.656, 0.11, 1.84, 1.123, -0.743, 2.077]
planner: RRTConnect
time_limit: 10
seed: 1
inflation: swept
