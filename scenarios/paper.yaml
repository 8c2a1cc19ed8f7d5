# The paper's experiments (section 4) on the shipped office map: destinations close to,
# at a medium distance from and far from the robot, the narrow passage, and unexpected
# obstacles that are not in the map (so not in the distance field) and that only VFF sees.
# Run: jde-eval scenarios/paper.yaml --json paper.json --png-dir figures
# Places: maps/generate.py (office layout; named in maps/README.md). Units: m, rad, s (sim).
robot: {radius: 0.25}
scenarios:
  - name: office-close              # 5 m along the main corridor
    map: office
    start: [2.0, 12.25, 0.0]
    goal: [7.0, 12.25]
    timeout_s: 60

  - name: office-medium             # corridor, then the door of room N2 (~14 m)
    map: office
    start: [2.0, 12.25, 0.0]
    goal: [12.0, 17.5]
    timeout_s: 120

  - name: office-remote             # the whole corridor, then lab E2 past its pillar (~40 m)
    map: office
    start: [2.0, 12.25, 0.0]
    goal: [37.0, 3.0]
    timeout_s: 240

  - name: office-remote-rooms       # room N5 to room SW3 through three doors (~46 m)
    map: office
    start: [36.0, 18.0, 3.1416]
    goal: [4.0, 3.0]
    timeout_s: 300

  - name: office-narrow-passage     # N1 → N2 through the 0.95 m passage instead of the corridor
    map: office
    start: [5.5, 19.5, 0.0]
    goal: [11.0, 18.5]
    timeout_s: 90

  - name: office-obstacle-crossing  # a person crossing the corridor in front of the robot
    map: office
    start: [2.0, 12.25, 0.0]
    goal: [16.0, 12.25]
    timeout_s: 120
    obstacles:
      - {circle: 0.3, path: [[9.0, 11.45], [9.0, 13.05]], speed: 0.4, loop: true, name: person}

  - name: office-obstacle-oncoming  # a cart coming down the corridor towards the robot
    map: office
    start: [2.0, 12.0, 0.0]
    goal: [16.0, 12.25]
    timeout_s: 150
    obstacles:
      - {box: [0.8, 0.5], path: [[18.0, 12.7], [3.0, 12.7]], speed: 0.3, loop: false,
         name: cart}

  - name: office-obstacle-blocking  # a box parked on the route (not in the map) at a door
    map: office
    start: [2.0, 12.25, 0.0]
    goal: [12.0, 17.5]
    timeout_s: 150
    obstacles:
      - {box: [0.6, 0.6], path: [[10.5, 12.3]], speed: 0.0, name: crate}
