# Synthetic MoveIt PlanningScene for the safeplan tests (MotionBenchMaker layout):
# a table and the can the goal configuration grasps and a thin wall beside it.
robot_model_name: panda
name: ""
fixed_frame_transforms:
  - transform: {translation: [0, 0, 0], rotation: [0, 0, 0, 1]}
    child_frame_id: world
world:
  collision_objects:
    - id: Can1
      primitives:
        - type: cylinder
          dimensions: [0.1, 0.03]
      primitive_poses:
        - position: [0.654, 0.202, 0.15]
          orientation: [0, 0, 0, 1]
    - id: table
      primitives:
        - type: box
          dimensions: [0.6, 1.4, 0.1]
      primitive_poses:
        - position: [0.55, 0, 0.05]
          orientation: [0, 0, 0, 1]
    - id: wall
      primitives:
        - type: box
          dimensions: [0.3, 0.01, 0.3]
      primitive_poses:
        - position: [0.6, -0.05, 0.25]
          orientation: [0, 0, 0.0998334, 0.9950042]
