# Behaviour benchmark scenarios on the office map (places: maps/README.md).
robot: {radius: 0.25}
scenarios:
  - name: close
    map: office
    start: [2.0, 12.25, 0.0]
    goal: [10.0, 12.25]
    timeout_s: 60
  - name: medium
    map: office
    start: [2.0, 12.25, 0.0]
    goal: [20.0, 18.5]
    timeout_s: 120
  - name: remote
    map: office
    start: [2.0, 12.25, 0.0]
    goal: [37.0, 3.0]
    timeout_s: 180
  - name: winding
    map: office
    start: [2.0, 12.25, 0.0]
    goal: [4.0, 2.5]
    timeout_s: 180
  - name: narrow
    map: office
    start: [4.0, 20.5, 0.0]
    goal: [12.0, 18.5]
    timeout_s: 120
  - name: bin-on-route
    map: office
    start: [2.0, 12.25, 0.0]
    goal: [14.0, 12.25]
    timeout_s: 90
    obstacles:
      - {circle: 0.3, path: [[7.0, 12.1]], speed: 0.0, loop: false, name: bin}
  - name: crossing-mover
    map: office
    start: [2.0, 12.25, 0.0]
    goal: [20.0, 18.5]
    timeout_s: 120
    obstacles:
      - {circle: 0.3, path: [[12.0, 11.4], [12.0, 13.1]], speed: 0.4, name: walker}
