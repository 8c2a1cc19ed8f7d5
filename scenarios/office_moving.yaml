# People on the office map (places: maps/README.md), none of them in the map: walking along
# the main corridor towards the robot or ahead of it, crossing the corridor and a room,
# stepping out of a door, a cart in the north-south corridor, two people at once, and a
# person standing in a door. Scripted movers keep their path whatever the robot does, so
# the robot must keep out of their way (a mover walking into a robot that stopped is still a
# contact). Run: jde-eval scenarios/office_moving.yaml --json moving.json
robot: {radius: 0.25}
scenarios:
  - name: corridor-oncoming         # a person walking down the corridor's middle at the robot
    map: office
    start: [2.0, 12.25, 0.0]
    goal: [26.0, 12.25]
    timeout_s: 150
    obstacles:
      - {circle: 0.3, path: [[25.0, 12.25], [3.0, 12.25]], speed: 0.9, loop: false,
         name: person}

  - name: corridor-oncoming-fast    # faster, a little off the middle
    map: office
    start: [2.0, 12.25, 0.0]
    goal: [26.0, 12.25]
    timeout_s: 150
    obstacles:
      - {circle: 0.3, path: [[25.0, 12.6], [3.0, 12.6]], speed: 1.3, loop: false,
         name: person}

  - name: corridor-overtake         # a slow walker ahead, going the same way
    map: office
    start: [2.0, 12.25, 0.0]
    goal: [28.0, 12.25]
    timeout_s: 150
    obstacles:
      - {circle: 0.3, path: [[6.0, 12.3], [36.0, 12.3]], speed: 0.5, loop: false,
         name: walker}

  - name: corridor-crossing-fast    # out of N2, across the corridor into SW2 at 1.1 m/s
    map: office
    start: [2.0, 12.25, 0.0]
    goal: [20.0, 12.25]
    timeout_s: 120
    obstacles:
      - {circle: 0.3, path: [[12.0, 16.0], [12.0, 13.6], [13.5, 10.9], [13.5, 8.5]],
         speed: 1.1, loop: false, name: person}

  - name: room-crossing             # a person crossing room N3 as the robot comes in
    map: office
    start: [20.0, 12.25, 1.5708]
    goal: [20.0, 20.0]
    timeout_s: 120
    obstacles:
      - {circle: 0.3, path: [[17.0, 17.0], [23.0, 17.0]], speed: 0.7, loop: true,
         name: person}

  - name: door-exit                 # a person stepping out of N2's door into the corridor
    map: office
    start: [2.0, 12.25, 0.0]
    goal: [20.0, 12.25]
    timeout_s: 120
    obstacles:
      - {circle: 0.3, path: [[12.0, 16.5], [12.0, 12.4], [18.0, 12.4]], speed: 0.8,
         loop: false, name: person}

  - name: ns-corridor-cart          # a cart coming up the north-south corridor
    map: office
    start: [19.75, 12.0, -1.5708]
    goal: [19.75, 1.5]
    timeout_s: 120
    obstacles:
      - {box: [0.8, 0.5], path: [[19.75, 1.0], [19.75, 11.0]], speed: 0.5, loop: false,
         name: cart}

  - name: two-people                # one coming down the corridor, one crossing it
    map: office
    start: [2.0, 12.25, 0.0]
    goal: [26.0, 12.25]
    timeout_s: 150
    obstacles:
      - {circle: 0.3, path: [[24.0, 12.0], [3.0, 12.0]], speed: 0.8, loop: false,
         name: oncoming}
      - {circle: 0.3, path: [[14.0, 11.35], [14.0, 13.15]], speed: 0.6, loop: true,
         name: crossing}

  - name: person-in-door            # someone standing in N3's door: through N4 and N3-N4
    map: office
    start: [14.0, 12.25, 0.0]
    goal: [20.0, 18.5]
    timeout_s: 150
    obstacles:
      - {circle: 0.3, path: [[20.0, 13.6]], speed: 0.0, name: standing}
