# A 10 x 6 m room with a pillar and one group of pedestrians walking round it.
version: 1
name: my-room
description: a small test room
world:
  bounds: [0, 0, 10, 6]
  walls:
    - [[0, 0], [10, 0], [10, 6], [0, 6], [0, 0]]
  boxes:
    - {center: [5, 3], size: [0.6, 0.6]}
robot:
  profile: turtlebot2
  radius: 0.3
  start: [1, 1, 0]
goals: [[9, 5], [1, 5], [9, 1]]
crowd:
  size: 6
  groups:
    - name: crossers
      routes:
        - [[1.5, 3], [5, 4.5], [8.5, 3], [5, 1.5]]  # around the pillar
      behaviours: {avoid: 0.6, curious: 0.2, scared: 0.2}
