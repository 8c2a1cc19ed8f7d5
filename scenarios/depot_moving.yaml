# People and a forklift on Nav2's depot map (../shared/benchmarks/maps beside the
# repository; paths relative to this file): along and across its aisles, in the pillar hall
# and the open area. Run: jde-eval scenarios/depot_moving.yaml --json depot.json
robot: {radius: 0.25}
scenarios:
  - name: depot-aisle-oncoming      # a person walking the south aisle at the robot
    map: ../../shared/benchmarks/maps/depot.yaml
    start: [1.5, 1.5, 0.0]
    goal: [28.5, 1.5]
    timeout_s: 200
    obstacles:
      - {circle: 0.3, path: [[27.0, 1.5], [3.0, 1.5]], speed: 1.0, loop: false,
         name: person}

  - name: depot-aisle-crossing      # two people crossing the south aisle between shelves
    map: ../../shared/benchmarks/maps/depot.yaml
    start: [1.5, 1.5, 0.0]
    goal: [28.5, 1.4]
    timeout_s: 200
    obstacles:
      - {circle: 0.3, path: [[17.0, 0.6], [17.0, 7.0]], speed: 0.7, loop: true, name: a}
      - {circle: 0.3, path: [[22.4, 7.0], [22.4, 0.6]], speed: 0.7, loop: true, name: b}

  - name: depot-pillars-walker      # a walker coming through the pillar hall
    map: ../../shared/benchmarks/maps/depot.yaml
    start: [10.0, 11.8, 0.0]
    goal: [28.0, 9.2]
    timeout_s: 150
    obstacles:
      - {circle: 0.3, path: [[27.0, 11.8], [11.0, 11.8]], speed: 0.8, loop: false,
         name: walker}

  - name: depot-forklift            # a 1.2 × 0.8 m forklift crossing the open area
    map: ../../shared/benchmarks/maps/depot.yaml
    start: [2.0, 8.0, 0.0]
    goal: [12.0, 8.0]
    timeout_s: 120
    obstacles:
      - {box: [1.2, 0.8], path: [[6.0, 2.0], [6.0, 13.5]], speed: 1.2, loop: true,
         name: forklift}

  - name: depot-open-two-walkers    # one walking at the robot, one across its way
    map: ../../shared/benchmarks/maps/depot.yaml
    start: [1.5, 7.5, 0.0]
    goal: [12.5, 7.5]
    timeout_s: 120
    obstacles:
      - {circle: 0.3, path: [[12.0, 7.3], [2.0, 7.7]], speed: 0.9, loop: false,
         name: oncoming}
      - {circle: 0.3, path: [[8.0, 2.0], [8.0, 13.0]], speed: 0.6, loop: true,
         name: crossing}
