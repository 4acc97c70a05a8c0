# A table and a fixture block on it whose pose is known only from probe contacts.
frame: world
obstacles:
  - name: table
    box: {size: [0.60, 1.00, 0.40]}
    position: [0.65, 0.0, 0.20]
  - name: fixture
    sensing: fixture_contacts.json    # features in the scene frame; shape from its "object"
