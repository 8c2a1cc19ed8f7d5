# The whole jde-nav stack, one container per process, all from one image (Dockerfile).
# SECURE BY DEFAULT: every process authenticates with its own role and the router enforces
# the role ACL. Make the credentials once (they are read from ./secrets, or JDE_SECRETS):
#
#   jde secrets secrets                    # (or: python -m bringup.jde secrets secrets)
#   docker compose up -d --build          (or Debian's docker-compose v1.29: docker-compose -f
#                                           compose.yaml up -d --build)
#   export JDE_ZENOH_CREDENTIALS=secrets/operator.env       # the operator's file, by path
#   jde-ctl --router tcp/127.0.0.1:7447 goal 3 2 --wait     # from the host, as the operator
#
# No password is in any environment: each service gets its role's file as a Compose secret
# (credentials.env; the router: the users file and, for its health check, the observer's),
# which the image's entrypoint (docker/entrypoint.py) copies to a 0600 file of user jde under
# /run/jde (a tmpfs) before it runs the service as jde; the service is told only the path
# (JDE_ZENOH_CREDENTIALS, JDE_ZENOH_USERS). On the host, likewise:
#   JDE_ZENOH_CREDENTIALS=secrets/operator.env jde-ctl --router tcp/127.0.0.1:7447 status
# TLS: scripts/make-certs.sh certs, then JDE_SCHEME=tls JDE_TLS_DIR=./certs docker compose up
# (the tools then use tls/127.0.0.1:7447 with --tls-ca certs/ca.pem); the router's private key
# is a secret too (certs/router.key, by path JDE_TLS_KEY), its certificates env data.
#
# Every process is a client of the `router` service, reached by its name on the Compose
# network (Zenoh multicast scouting does not cross containers: endpoints are explicit). The
# router port is published on the host's loopback only; set JDE_ROUTER_BIND=0.0.0.0 to let
# other hosts (e.g. schemas running elsewhere, with their role's credentials) connect.
# Real-time priority (the motor path's SCHED_FIFO, see ARCHITECTURE.md) is an opt-in override,
# since many engines refuse the rlimit it needs (every container would fail to start):
#   docker compose -f compose.yaml -f compose.rt.yaml up -d --build
# Without it each process says once that its real-time priority was refused and runs at the
# normal priority.
# Variables: JDE_SECRETS, JDE_SCHEME, JDE_TLS_DIR, JDE_IMAGE, JDE_BASE_IMAGE, JDE_ROUTER_BIND,
# JDE_ROUTER_PORT, JDE_ROBOT, JDE_MAP, JDE_RATE, JDE_HEALTH_INTERVAL.

x-jde: &jde
  image: ${JDE_IMAGE:-jde-nav:latest}
  restart: unless-stopped
  environment: &environment
    JDE_ROUTER: ${JDE_SCHEME:-tcp}/router:7447
    JDE_ROBOT: ${JDE_ROBOT:-robot}
    JDE_ZENOH_CREDENTIALS: /run/jde/credentials.env
  # The private copies of the secrets (docker/entrypoint.py): in memory, never on a disk.
  tmpfs:
    - /run/jde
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
    command: ["python", "/opt/jde/docker/router.py", "--router", "${JDE_SCHEME:-tcp}/0.0.0.0:7447"]
    environment:
      <<: *environment
      JDE_ZENOH_USERS: /run/jde/users.txt
      # Read only on a tls/ endpoint; the env file holds the (public) certificates.
      JDE_TLS_KEY: /run/jde/tls.key
    secrets:
      - source: users
        target: users.txt
      - source: observer
        target: credentials.env
      - source: tls-key
        target: tls.key
    env_file:
      - ${JDE_TLS_DIR:-./docker/no-tls}/router.env
    ports:
      - "${JDE_ROUTER_BIND:-127.0.0.1}:${JDE_ROUTER_PORT:-7447}:7447"
    depends_on: []
    healthcheck:
      test: ["CMD", "python", "/opt/jde/docker/entrypoint.py", "python",
             "/opt/jde/docker/healthcheck.py", "router"]
      interval: ${JDE_HEALTH_INTERVAL:-10s}
      timeout: 5s
      retries: 3
      start_period: 30s

  runtime:
    <<: *jde
    env_file:
      - ${JDE_TLS_DIR:-./docker/no-tls}/client.env
    secrets:
      - source: runtime
        target: credentials.env
    command: ["jde-runtime", "--external-router"]
    healthcheck:
      test: ["CMD", "python", "/opt/jde/docker/entrypoint.py", "python",
             "/opt/jde/docker/healthcheck.py", "runtime"]
      interval: ${JDE_HEALTH_INTERVAL:-10s}
      timeout: 5s
      retries: 3
      start_period: 30s

  sim:
    <<: *jde
    env_file:
      - ${JDE_TLS_DIR:-./docker/no-tls}/client.env
    secrets:
      - source: sim
        target: credentials.env
    command: ["jde-sim", "--map", "${JDE_MAP:-office}", "--rate", "${JDE_RATE:-1}"]
    healthcheck:
      test: ["CMD", "python", "/opt/jde/docker/entrypoint.py", "python",
             "/opt/jde/docker/healthcheck.py", "sim"]
      interval: ${JDE_HEALTH_INTERVAL:-10s}
      timeout: 5s
      retries: 3
      start_period: 30s

  navigation:
    <<: *jde
    env_file:
      - ${JDE_TLS_DIR:-./docker/no-tls}/client.env
    secrets:
      - source: navigation
        target: credentials.env
    command: ["jde-schema", "navigation", "--clock", "sim"]
    volumes:
      - traces:/var/lib/jde/traces
    healthcheck:
      test: ["CMD", "python", "/opt/jde/docker/entrypoint.py", "python",
             "/opt/jde/docker/healthcheck.py", "schema", "navigation"]
      interval: ${JDE_HEALTH_INTERVAL:-10s}
      timeout: 5s
      retries: 3
      start_period: 30s

  build-gradient:
    <<: *jde
    env_file:
      - ${JDE_TLS_DIR:-./docker/no-tls}/client.env
    secrets:
      - source: build-gradient
        target: credentials.env
    command: ["jde-schema", "build-gradient", "--clock", "sim"]
    healthcheck:
      test: ["CMD", "python", "/opt/jde/docker/entrypoint.py", "python",
             "/opt/jde/docker/healthcheck.py", "schema", "build-gradient"]
      interval: ${JDE_HEALTH_INTERVAL:-10s}
      timeout: 5s
      retries: 3
      start_period: 30s

  follow-gradient:
    <<: *jde
    env_file:
      - ${JDE_TLS_DIR:-./docker/no-tls}/client.env
    secrets:
      - source: follow-gradient
        target: credentials.env
    command: ["jde-schema", "follow-gradient", "--clock", "sim"]
    healthcheck:
      test: ["CMD", "python", "/opt/jde/docker/entrypoint.py", "python",
             "/opt/jde/docker/healthcheck.py", "schema", "follow-gradient"]
      interval: ${JDE_HEALTH_INTERVAL:-10s}
      timeout: 5s
      retries: 3
      start_period: 30s

  vff:
    <<: *jde
    env_file:
      - ${JDE_TLS_DIR:-./docker/no-tls}/client.env
    secrets:
      - source: vff
        target: credentials.env
    command: ["jde-schema", "vff", "--clock", "sim"]
    healthcheck:
      test: ["CMD", "python", "/opt/jde/docker/entrypoint.py", "python",
             "/opt/jde/docker/healthcheck.py", "schema", "vff"]
      interval: ${JDE_HEALTH_INTERVAL:-10s}
      timeout: 5s
      retries: 3
      start_period: 30s

  obstacles:
    <<: *jde
    env_file:
      - ${JDE_TLS_DIR:-./docker/no-tls}/client.env
    secrets:
      - source: obstacles
        target: credentials.env
    command: ["jde-schema", "obstacles", "--clock", "sim"]
    healthcheck:
      test: ["CMD", "python", "/opt/jde/docker/entrypoint.py", "python",
             "/opt/jde/docker/healthcheck.py", "schema", "obstacles"]
      interval: ${JDE_HEALTH_INTERVAL:-10s}
      timeout: 5s
      retries: 3
      start_period: 30s

  give-way:
    <<: *jde
    env_file:
      - ${JDE_TLS_DIR:-./docker/no-tls}/client.env
    secrets:
      - source: give-way
        target: credentials.env
    command: ["jde-schema", "give-way", "--clock", "sim"]
    healthcheck:
      test: ["CMD", "python", "/opt/jde/docker/entrypoint.py", "python",
             "/opt/jde/docker/healthcheck.py", "schema", "give-way"]
      interval: ${JDE_HEALTH_INTERVAL:-10s}
      timeout: 5s
      retries: 3
      start_period: 30s

  recovery:
    <<: *jde
    env_file:
      - ${JDE_TLS_DIR:-./docker/no-tls}/client.env
    secrets:
      - source: recovery
        target: credentials.env
    command: ["jde-schema", "recovery", "--clock", "sim"]
    healthcheck:
      test: ["CMD", "python", "/opt/jde/docker/entrypoint.py", "python",
             "/opt/jde/docker/healthcheck.py", "schema", "recovery"]
      interval: ${JDE_HEALTH_INTERVAL:-10s}
      timeout: 5s
      retries: 3
      start_period: 30s

volumes:
  traces:

# File secrets (jde secrets DIR; the router's TLS key from scripts/make-certs.sh DIR, a
# placeholder without TLS): bind mounts readable by root only, see docker/entrypoint.py.
secrets:
  tls-key:
    file: ${JDE_TLS_DIR:-./docker/no-tls}/router.key
  users:
    file: ${JDE_SECRETS:-./secrets}/users.txt
  observer:
    file: ${JDE_SECRETS:-./secrets}/observer.env
  runtime:
    file: ${JDE_SECRETS:-./secrets}/runtime.env
  sim:
    file: ${JDE_SECRETS:-./secrets}/sim.env
  navigation:
    file: ${JDE_SECRETS:-./secrets}/navigation.env
  build-gradient:
    file: ${JDE_SECRETS:-./secrets}/build-gradient.env
  follow-gradient:
    file: ${JDE_SECRETS:-./secrets}/follow-gradient.env
  vff:
    file: ${JDE_SECRETS:-./secrets}/vff.env
  obstacles:
    file: ${JDE_SECRETS:-./secrets}/obstacles.env
  give-way:
    file: ${JDE_SECRETS:-./secrets}/give-way.env
  recovery:
    file: ${JDE_SECRETS:-./secrets}/recovery.env
