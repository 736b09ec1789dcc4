# The target stands at the centre of a 2.4 m table: no base position reaches it.
name: unreachable-demo
family: unreachable
robot: {base: [-2.0, 0.0, 0.0]}
tables:
  - {name: table1, center: [0.0, 0.0], size: [2.4, 2.4, 0.7]}
obstacles: []
boxes:
  - {name: box1, on: table1, pose: [0.0, 0.0, 0.0], size: [0.05, 0.05, 0.12]}
  - {name: box2, on: table1, pose: [-1.0, 0.5, 0.3], size: [0.06, 0.05, 0.1]}
goal: (Holding box1)
