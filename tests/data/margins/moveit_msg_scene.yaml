# PlanningScene message as MoveIt writes it: numeric types, dict poses, object pose,
# an inline mesh and a named fixed frame
name: msg_style
robot_model_name: panda
is_diff: false
fixed_frame_transforms:
  - child_frame_id: shelf_frame
    transform:
      translation: {x: 0.5, y: 0.1, z: 0.0}
      rotation: {x: 0.0, y: 0.0, z: 0.0, w: 1.0}
world:
  collision_objects:
    - header: {frame_id: shelf_frame}
      id: shelf
      pose:
        position: {x: 0.0, y: 0.0, z: 0.25}
        orientation: {x: 0.0, y: 0.0, z: 0.0, w: 1.0}
      primitives:
        - type: 1
          dimensions: [0.8, 0.8, 0.02]
        - type: 3
          dimensions: [0.3, 0.01]
      primitive_poses:
        - position: {x: 0.0, y: 0.0, z: 0.01173}
          orientation: {x: 0.0, y: 0.0, z: 0.0, w: 1.0}
        - position: {x: 0.3, y: 0.3, z: 0.15}
          orientation: {x: 0.0, y: 0.0, z: 0.0, w: 1.0}
      operation: 0
    - header: {frame_id: world}
      id: wedge
      meshes:
        - vertices:
            - {x: 0.0, y: 0.0, z: 0.0}
            - {x: 0.05, y: 0.0, z: 0.0}
            - {x: 0.0, y: 0.05, z: 0.0}
            - {x: 0.0, y: 0.0, z: 0.05}
          triangles:
            - {vertex_indices: [0, 2, 1]}
            - {vertex_indices: [0, 1, 3]}
            - {vertex_indices: [0, 3, 2]}
            - {vertex_indices: [1, 2, 3]}
      mesh_poses:
        - position: {x: 0.8, y: 0.0, z: 0.3}
          orientation: {x: 0.0, y: 0.0, z: 0.0, w: 1.0}
