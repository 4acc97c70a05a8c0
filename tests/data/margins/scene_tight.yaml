# the table 0.3 mm under the nominal box: closer than the margin along -z (0.5 mm)
frame: world
obstacles:
  - name: table
    box: {size: [0.8, 0.8, 0.02]}
    position: [0.5, 0.1, 0.26223]
  - name: rock
    mesh: {path: rock.obj}
    position: [0.3, 0.3, 0.3]
    quaternion: [0.0, 0.0, 0.3826834, 0.9238795]
