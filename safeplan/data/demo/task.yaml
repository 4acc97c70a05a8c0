# safeplan demo: the arm6 carries a box it knows only from six noisy contacts,
# from above the table into the shelf, on a path certified for every pose the data allow.
robot: {builtin: arm6}
scene: scene.yaml
grasp:
  link: tool0
  object: {box: {size: [0.12, 0.08, 0.05]}}
  sensing: contacts.json
  touching: [finger_left, finger_right]
start: [-0.549, -0.064, 1.642, 1.59, 0.531, 1.93]
goal: [1.579, 0.301, 1.362, 0.292, -0.093, -2.7]
planner: RRTConnect
time_limit: 10
seed: 1
inflation: swept
