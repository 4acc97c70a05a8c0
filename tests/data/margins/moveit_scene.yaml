# MotionBenchMaker / robowflex style: type names, list poses, package:// meshes
world:
  collision_objects:
    - header:
        frame_id: world
      id: table
      primitives:
        - type: box
          dimensions: [0.8, 0.8, 0.02]
      primitive_poses:
        - position: [0.5, 0.1, 0.26173]
          orientation: [0, 0, 0, 1]
    - header:
        frame_id: world
      id: post
      primitives:
        - type: cylinder
          dimensions: [0.3, 0.02]
      primitive_poses:
        - position: [0.5, 0.01206, 0.3]
          orientation: [0, 0, 0, 1]
    - header:
        frame_id: world
      id: rock
      meshes:
        - resource: "package://margins/rock.obj"
      mesh_poses:
        - position: [0.3, 0.3, 0.3]
          orientation: [0, 0, 0, 1]
fixed_frame_transforms:
  - child_frame_id: world
    transform:
      translation: [0, 0, 0]
      rotation: [0, 0, 0, 1]
