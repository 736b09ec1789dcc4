# Two boxes to clean in sink1, cook on stove1 (table2); box0 then goes on plate1 (task kitchen).
name: kitchen-demo
family: kitchen
task: kitchen
robot: {base: [1.726, -0.63, 0.34]}
tables:
  - {name: table1, center: [0.0, 0.0], size: [1.49, 0.84, 0.67]}
  - {name: table2, center: [-0.042, -1.801], size: [0.94, 0.63, 0.7]}
obstacles: []
boxes:
  - {name: box0, on: table1, pose: [0.553, -0.14, -1.571], size: [0.053, 0.051, 0.136]}
  - {name: box1, on: table1, pose: [0.143, -0.334, 1.571], size: [0.041, 0.058, 0.081]}
regions:
  - {name: plate1, on: table1, center: [0.558, 0.266], size: [0.2, 0.2]}
  - {name: sink1, on: table2, center: [0.274, -1.919], size: [0.155, 0.155], kind: sink}
  - {name: stove1, on: table2, center: [-0.277, -1.676], size: [0.155, 0.155], kind: stove}
goal: (and (Cleaned box0) (Cooked box0) (Cleaned box1) (Cooked box1) (On box0 plate1))
