# The demo task with a probed post on the table in the way: both the held box and the
# post are known only from contacts; the path is certified for every pair of poses.
robot: {builtin: arm6}
scene: probed_post.scene.yaml
grasp:
  link: tool0
  object: {box: {size: [0.12, 0.08, 0.05]}}
  sensing: ../demo/contacts.json
  touching: [finger_left, finger_right]
start: [-0.549, -0.064, 1.642, 1.59, 0.531, 1.93]
goal: [1.579, 0.301, 1.362, 0.292, -0.093, -2.7]
planner: RRTConnect
time_limit: 10
seed: 1
inflation: swept
