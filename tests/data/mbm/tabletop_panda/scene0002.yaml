# Synthetic MoveIt PlanningScene for the safeplan tests (MotionBenchMaker layout):
# a table and the can the goal configuration grasps.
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
        - position: [0.494, -0.416, 0.15]
          orientation: [0, 0, 0, 1]
    - id: table
      primitives:
        - type: box
          dimensions: [0.6, 1.4, 0.1]
      primitive_poses:
        - position: [0.55, 0, 0.05]
          orientation: [0, 0, 0, 1]
