# The whole jde-nav stack, one container per process, all from one image (Dockerfile).
#
#   docker compose up -d --build          (or Debian's docker-compose v1.29: docker-compose -f
#                                           compose.yaml up -d --build)
#   jde-ctl --router tcp/127.0.0.1:7447 goal 3 2 --wait     # from the host
#
# Every process is a client of the `router` service, reached by its name on the Compose
# network (Zenoh multicast scouting does not cross containers: endpoints are explicit). The
# router port is published on the host's loopback only; set JDE_ROUTER_BIND=0.0.0.0 to let
# other hosts (e.g. schemas running elsewhere) connect.
# Variables: JDE_IMAGE, JDE_BASE_IMAGE, JDE_ROUTER_BIND, JDE_ROUTER_PORT, JDE_ROBOT, JDE_MAP,
# JDE_RATE, JDE_HEALTH_INTERVAL.

x-jde: &jde
  image: ${JDE_IMAGE:-jde-nav:latest}
  restart: unless-stopped
  environment:
    JDE_ROUTER: tcp/router:7447
    JDE_ROBOT: ${JDE_ROBOT:-robot}
  init: true
  depends_on:
    router:
      condition: service_healthy

services:
  router:
    <<: *jde
    build:
      context: .
      args:
        BASE_IMAGE: ${JDE_BASE_IMAGE:-python:3.11-slim-bookworm}
    command: ["python", "/opt/jde/docker/router.py", "--router", "tcp/0.0.0.0:7447"]
    ports:
      - "${JDE_ROUTER_BIND:-127.0.0.1}:${JDE_ROUTER_PORT:-7447}:7447"
    depends_on: []
    healthcheck:
      test: ["CMD", "python", "/opt/jde/docker/healthcheck.py", "router"]
      interval: ${JDE_HEALTH_INTERVAL:-10s}
      timeout: 5s
      retries: 3
      start_period: 30s

  runtime:
    <<: *jde
    command: ["jde-runtime", "--external-router"]
    healthcheck:
      test: ["CMD", "python", "/opt/jde/docker/healthcheck.py", "runtime"]
      interval: ${JDE_HEALTH_INTERVAL:-10s}
      timeout: 5s
      retries: 3
      start_period: 30s

  sim:
    <<: *jde
    command: ["jde-sim", "--map", "${JDE_MAP:-office}", "--rate", "${JDE_RATE:-1}"]
    healthcheck:
      test: ["CMD", "python", "/opt/jde/docker/healthcheck.py", "sim"]
      interval: ${JDE_HEALTH_INTERVAL:-10s}
      timeout: 5s
      retries: 3
      start_period: 30s

  navigation:
    <<: *jde
    command: ["jde-schema", "navigation", "--clock", "sim"]
    volumes:
      - traces:/var/lib/jde/traces
    healthcheck:
      test: ["CMD", "python", "/opt/jde/docker/healthcheck.py", "schema", "navigation"]
      interval: ${JDE_HEALTH_INTERVAL:-10s}
      timeout: 5s
      retries: 3
      start_period: 30s

  build-gradient:
    <<: *jde
    command: ["jde-schema", "build-gradient", "--clock", "sim"]
    healthcheck:
      test: ["CMD", "python", "/opt/jde/docker/healthcheck.py", "schema", "build-gradient"]
      interval: ${JDE_HEALTH_INTERVAL:-10s}
      timeout: 5s
      retries: 3
      start_period: 30s

  follow-gradient:
    <<: *jde
    command: ["jde-schema", "follow-gradient", "--clock", "sim"]
    healthcheck:
      test: ["CMD", "python", "/opt/jde/docker/healthcheck.py", "schema", "follow-gradient"]
      interval: ${JDE_HEALTH_INTERVAL:-10s}
      timeout: 5s
      retries: 3
      start_period: 30s

  vff:
    <<: *jde
    command: ["jde-schema", "vff", "--clock", "sim"]
    healthcheck:
      test: ["CMD", "python", "/opt/jde/docker/healthcheck.py", "schema", "vff"]
      interval: ${JDE_HEALTH_INTERVAL:-10s}
      timeout: 5s
      retries: 3
      start_period: 30s

volumes:
  traces:
