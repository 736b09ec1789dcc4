# The pour example's scene: a jug (box1) and a cup (box2) on one table.
name: pour-demo
family: custom
task: task.py
robot: {base: [-1.4, 0.0, 0.0]}
tables:
  - {name: table1, center: [0.0, 0.0], size: [1.2, 0.8, 0.7]}
obstacles: []
boxes:
  - {name: box1, on: table1, pose: [-0.4, 0.1, 0.3], size: [0.05, 0.05, 0.12]}
  - {name: box2, on: table1, pose: [-0.35, -0.2, 0.0], size: [0.06, 0.06, 0.08]}
  - {name: box3, on: table1, pose: [0.15, 0.25, 0.8], size: [0.05, 0.06, 0.14]}
goal: (Poured box1 box2)
