# Low walls close the target's +y and -y faces; +z and the edge side (-x) stay free.
name: blocked-demo
family: blocked
robot: {base: [-1.4, 0.6, 0.0]}
tables:
  - {name: table1, center: [0.0, 0.0], size: [1.2, 0.8, 0.7]}
obstacles:
  - {name: wall1, on: table1, pose: [-0.45, 0.09, 0.0], size: [0.04, 0.02, 0.1]}
  - {name: wall2, on: table1, pose: [-0.45, -0.09, 0.0], size: [0.04, 0.02, 0.1]}
boxes:
  - {name: box1, on: table1, pose: [-0.45, 0.0, 0.0], size: [0.05, 0.05, 0.14]}
  - {name: box2, on: table1, pose: [0.2, 0.2, 0.5], size: [0.06, 0.06, 0.1]}
goal: (Holding box1)
