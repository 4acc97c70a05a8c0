# The demo's table and shelf, and a post on the table whose pose is known only from
# seven probe contacts (post_contacts.json, world frame).
frame: world
obstacles:
  - name: table
    box: {size: [0.60, 1.00, 0.40]}
    position: [0.65, 0.0, 0.20]
  - name: post
    box: {size: [0.10, 0.10, 0.30]}
    sensing: probed_post.contacts.json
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
