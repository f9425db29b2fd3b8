# A 24 x 8 m concourse: commuters stream through it both ways (one-way flows with sources
# and sinks) and a few pedestrians pace back and forth in front of a kiosk (docs/worlds.md).
version: 1
name: concourse
description: one-way flows through a concourse, past a kiosk
world:
  bounds: [0, 0, 24, 8]
  walls:
    - [[0, 0], [24, 0], [24, 8], [0, 8], [0, 0]]
  boxes:
    - {center: [12, 4.5], size: [2, 1]}  # the kiosk
  circles:
    - {center: [5, 4.2], radius: 0.3}  # plants
    - {center: [19, 4.3], radius: 0.3}
robot:
  start: [3, 4, 0]
goals: [[21, 3.5], [12, 7], [3, 5.5], [16, 1.5], [8, 6.5], [21, 5]]
crowd:
  size: 26
  groups:
    - name: eastbound
      weight: 14
      walk: one_way
      routes:
        - [[1, 2.5], [11, 2.5], [23, 3]]
        - [[1, 6.5], [14, 6.5], [23, 6]]
      flow:
        rate: 0.4                           # pedestrians per second, Poisson arrivals
        source: {rect: [0.5, 1.5, 1.5, 7]}  # they enter anywhere across the west end
        sink: {rect: [22.5, 1, 23.5, 7]}    # and leave at the east end
    - name: westbound
      weight: 8
      walk: one_way
      group_size: [1, 2]
      routes:
        - [[23, 5], [12, 6.5], [1, 5]]
      flow: {arrivals: keep}  # its 8 of the 26 always walking: one enters as one leaves
    - name: kiosk
      weight: 4
      walk: back_and_forth
      routes:
        - [[9, 3.5], [9, 1.2], [15, 1.2], [15, 3.5]]
