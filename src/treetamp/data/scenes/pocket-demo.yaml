# In the shape of PDDLStream's PR2 `blocked` (run there with -n 0): box0 stands in a pocket
# of three walls; box1 stands in front of its only open side, so box1 must be moved before
# box0 can be grasped; the goal puts box0 on a plate on the second table.
name: pocket-demo
family: rearrange
robot: {base: [-1.3, 0.0, 0.0]}
tables:
  - {name: table1, center: [0.0, 0.0], size: [1.0, 0.8, 0.72]}
  - {name: table2, center: [-0.2, 1.6], size: [0.8, 0.6, 0.72]}
obstacles:
  - {name: wall_back, on: table1, pose: [-0.28, 0.0, 0.0], size: [0.02, 0.22, 0.2]}
  - {name: wall_left, on: table1, pose: [-0.325, 0.09, 0.0], size: [0.07, 0.02, 0.2]}
  - {name: wall_right, on: table1, pose: [-0.325, -0.09, 0.0], size: [0.07, 0.02, 0.2]}
boxes:
  - {name: box0, on: table1, pose: [-0.34, 0.0, 0.0], size: [0.05, 0.05, 0.14]}
  - {name: box1, on: table1, pose: [-0.42, 0.0, 0.0], size: [0.05, 0.06, 0.16]}
regions:
  - {name: plate, on: table2, center: [-0.2, 1.42], size: [0.2, 0.2]}
goal: (On box0 plate)
