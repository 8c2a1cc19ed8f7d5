# Scenarios on public maps nobody on this project drew (Nav2's maps, see
# ../shared/benchmarks/README.md beside the repository). Paths are relative to this file.
# Run: jde-eval scenarios/public.yaml --json public.json
robot: {radius: 0.25}
scenarios:
  - name: depot-across              # Nav2 depot, one end to the other (~27 m)
    map: ../../shared/benchmarks/maps/depot.yaml
    start: [1.5, 1.6, 0.0]
    goal: [28.5, 1.4]
    timeout_s: 240

  - name: depot-diagonal            # Nav2 depot, lower-left to upper-right between shelves
    map: ../../shared/benchmarks/maps/depot.yaml
    start: [1.5, 1.6, 0.0]
    goal: [24.2, 13.8]
    timeout_s: 240

  - name: depot-obstacle            # a person walking across the depot's lower aisle
    map: ../../shared/benchmarks/maps/depot.yaml
    start: [1.5, 1.6, 0.0]
    goal: [28.5, 1.4]
    timeout_s: 300
    obstacles:
      - {circle: 0.3, path: [[12.0, 0.9], [12.0, 2.6]], speed: 0.3, loop: true}

  - name: tb3-sandbox-across        # TurtleBot3 world, around the pillars
    map: ../../shared/benchmarks/maps/tb3_sandbox.yaml
    start: [-2.3, 0.0, 0.0]
    goal: [2.1, 0.4]
    timeout_s: 90

  - name: circular-across           # Nav2 system-test circular map
    map: ../../shared/benchmarks/maps/map_circular.yaml
    start: [-2.4, 0.0, 0.0]
    goal: [2.1, 0.6]
    timeout_s: 90
