# Harder variant of the demo scene: the same table, a narrower and lower shelf
# (inner width 0.26 m instead of 0.34 m, 0.25 m between the boards instead of 0.33 m).
frame: world
obstacles:
  - name: table
    box: {size: [0.60, 1.00, 0.40]}
    position: [0.65, 0.0, 0.20]
  - name: shelf_board_low
    box: {size: [0.26, 0.36, 0.02]}
    position: [0.0, 0.68, 0.45]
  - name: shelf_board_high
    box: {size: [0.26, 0.36, 0.02]}
    position: [0.0, 0.68, 0.72]
  - name: shelf_back
    box: {size: [0.30, 0.02, 0.82]}
    position: [0.0, 0.87, 0.41]
  - name: shelf_side_left
    box: {size: [0.02, 0.38, 0.82]}
    position: [-0.14, 0.68, 0.41]
  - name: shelf_side_right
    box: {size: [0.02, 0.38, 0.82]}
    position: [0.14, 0.68, 0.41]
