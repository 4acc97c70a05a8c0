# The demo table split by a thin divider (2 cm thick, 0.40 m tall) across its middle,
# under a canopy board 0.64 m above the table top, with the demo shelf beside the robot.
frame: world
obstacles:
  - name: table
    box: {size: [0.60, 1.00, 0.40]}
    position: [0.65, 0.0, 0.20]
  - name: divider
    box: {size: [0.75, 0.02, 0.40]}
    position: [0.575, 0.0, 0.60]
  - name: canopy
    box: {size: [0.80, 1.00, 0.02]}
    position: [0.55, 0.0, 1.05]
  - name: shelf_board_low
    box: {size: [0.36, 0.36, 0.02]}
    position: [0.0, 0.68, 0.45]
  - name: shelf_board_high
    box: {size: [0.36, 0.36, 0.02]}
    position: [0.0, 0.68, 0.80]
  - name: shelf_back
    box: {size: [0.36, 0.02, 0.90]}
    position: [0.0, 0.87, 0.45]
  - name: shelf_side_left
    box: {size: [0.02, 0.38, 0.90]}
    position: [-0.19, 0.68, 0.45]
  - name: shelf_side_right
    box: {size: [0.02, 0.38, 0.90]}
    position: [0.19, 0.68, 0.45]
