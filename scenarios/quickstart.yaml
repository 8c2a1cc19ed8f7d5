# The smallest run: the shipped small map, across the door into the other room.
# jde-eval scenarios/quickstart.yaml --json run.json --png-dir figures
robot: {radius: 0.25}
scenarios:
  - name: small-through-door
    map: small
    start: [1.5, 1.5, 0.0]
    goal: [8.5, 6.5]
    timeout_s: 60
