# Many boxes; the target's -y and +x faces are closed by neighbours, pillars on the floor
# leave a narrow passage between the start and the table.
name: cluttered-demo
family: cluttered
robot: {base: [2.2, -1.6, 3.1416]}
tables:
  - {name: table1, center: [0.0, 0.0], size: [1.6, 1.0, 0.75]}
obstacles:
  - {name: pillar1, on: floor, pose: [1.4, -0.2, 0.0], size: [0.3, 1.6, 1.2]}
  - {name: pillar2, on: floor, pose: [0.6, -1.5, 0.0], size: [0.6, 0.3, 1.2]}
boxes:
  - {name: box1, on: table1, pose: [-0.2, -0.38, 0.0], size: [0.05, 0.05, 0.14]}
  - {name: box2, on: table1, pose: [-0.2, -0.30, 0.0], size: [0.06, 0.06, 0.15]}
  - {name: box3, on: table1, pose: [-0.07, -0.37, 0.0], size: [0.05, 0.05, 0.16]}
  - {name: box4, on: table1, pose: [0.3, -0.3, 0.4], size: [0.05, 0.05, 0.12]}
  - {name: box5, on: table1, pose: [0.5, 0.1, 1.0], size: [0.06, 0.05, 0.1]}
  - {name: box6, on: table1, pose: [-0.5, 0.2, 0.2], size: [0.05, 0.06, 0.12]}
  - {name: box7, on: table1, pose: [0.0, 0.3, 0.0], size: [0.06, 0.06, 0.18]}
  - {name: box8, on: table1, pose: [0.6, -0.35, 2.0], size: [0.05, 0.05, 0.1]}
goal: (Holding box1)
