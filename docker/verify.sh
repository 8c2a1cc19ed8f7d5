#!/usr/bin/env bash
# End-to-end check of the Compose stack on this machine, with no container registry:
#   1. installs docker.io, docker-compose and debootstrap with apt when missing (root only),
#   2. starts dockerd when no engine answers (and stops it again at the end),
#   3. builds the local base image with debootstrap (docker/base-image.sh; cached),
#   4. builds wheels of jde-nav and every dependency on the host (pip wheel), so the image
#      build installs them with --no-index and needs no network,
#   5. makes the credentials of every role (jde secrets) and starts the secure stack
#      (docker-compose up -d, authentication + role ACL) on a free loopback port,
#   6. waits until every service is healthy, checks that a client without credentials is
#      refused, sends a goal with jde-ctl as the operator from the host through the published
#      router port and checks that it is reached (exit 0), and that no process of any container
#      has a password in its environment (/proc/PID/environ) while its 0600 file holds it
#      (with JDE_VERIFY_TLS=1: over TLS, certificates from scripts/make-certs.sh, and neither
#      has any process the router's private key, which its 0600 file /run/jde/tls.key holds),
#   7. tears everything down (containers, network, volume, our image; the build stage stays
#      as the next build's cache, the dependencies' layer above all) and prints timings.
#
# usage: sudo docker/verify.sh        env: JDE_VERIFY_GOAL ("X Y", default "20 3" on the
#        office map: east-west corridor, then south), JDE_VERIFY_TIMEOUT (s for the goal, default 180),
#        JDE_VERIFY_RT=1 (also compose.rt.yaml: the real-time override), JDE_VERIFY_TLS=1 (the
#        stack over TLS: tls/ links, the router's key as a Compose secret), JDE_KEEP_IMAGE=1,
#        JDE_KEEP_DOCKERD=1, JDE_HEALTH_TIMEOUT (s, default 180), PYTHON (host interpreter for
#        the wheels and the host venv of jde / jde-ctl, default python3).
set -euo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
python="${PYTHON:-python3}"
goal=(${JDE_VERIFY_GOAL:-20 3})
goal_timeout="${JDE_VERIFY_TIMEOUT:-180}"
health_timeout="${JDE_HEALTH_TIMEOUT:-180}"
project="jdeverify$$"
image="jde-nav:verify-$$"
base_image="${JDE_BASE_IMAGE:-jde-nav-base:bookworm}"
work="$(mktemp -d /tmp/jde-verify.XXXXXX)"
started_dockerd=""
compose_up=""
t0=$SECONDS
declare -a timings=()
compose_files=(-f compose.yaml)
[[ -n "${JDE_VERIFY_RT:-}" ]] && compose_files+=(-f compose.rt.yaml)
scheme=tcp
tls_dir="$repo/docker/no-tls"
if [[ -n "${JDE_VERIFY_TLS:-}" ]]; then
    scheme=tls
    tls_dir="$work/certs"
    # The host tools trust the stack's CA (jde-ctl reads JDE_TLS_CA).
    export JDE_TLS_CA="$tls_dir/ca.pem"
fi

step() { echo "== $*"; step_start=$SECONDS; }
done_step() { timings+=("$1: $((SECONDS - step_start)) s"); }
compose() {
    JDE_SECRETS="$work/secrets" JDE_SCHEME="$scheme" JDE_TLS_DIR="$tls_dir" \
    JDE_IMAGE="$image" JDE_BASE_IMAGE="$base_image" JDE_ROUTER_PORT="$port" \
        JDE_HEALTH_INTERVAL=3s docker-compose -p "$project" "${compose_files[@]}" "$@"
}

cleanup() {
    local status=$?
    set +e
    if [[ -n "$compose_up" ]]; then
        if (( status != 0 )); then
            echo "== logs of the stack (last lines of each service)"
            compose logs --no-color --tail=30 2>&1 | tail -200
        fi
        echo "== docker-compose down"
        compose down -v --remove-orphans --timeout 10 >/dev/null 2>&1
    fi
    if [[ -z "${JDE_KEEP_IMAGE:-}" ]] && docker image inspect "$image" >/dev/null 2>&1; then
        docker image rm "$image" >/dev/null
        # The build stage's images are the build cache of the next run (the dependencies'
        # layer above all): only those unused for a week go.
        docker image prune -f --filter "label=jde-nav.stage=build" --filter "until=168h" >/dev/null
    fi
    if [[ -n "$started_dockerd" && -z "${JDE_KEEP_DOCKERD:-}" ]]; then
        kill "$started_dockerd" 2>/dev/null && wait "$started_dockerd" 2>/dev/null
    fi
    rm -rf "$work"
    echo "== timings"
    printf '   %s\n' "${timings[@]}" "total: $((SECONDS - t0)) s"
    if (( status == 0 )); then echo "VERIFY OK"; else echo "VERIFY FAILED (status $status)"; fi
    exit "$status"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

[[ $(id -u) == 0 ]] || { echo "verify.sh: run as root (apt, dockerd, debootstrap)" >&2; exit 2; }

step "tools"
missing=()
command -v dockerd >/dev/null || missing+=(docker.io)
command -v docker-compose >/dev/null || missing+=(docker-compose)
command -v debootstrap >/dev/null || missing+=(debootstrap)
if (( ${#missing[@]} )); then
    apt-get update -q >/dev/null
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q "${missing[@]}" >/dev/null
fi
done_step "tools (${missing[*]:-none} installed)"

step "docker engine"
if ! docker info >/dev/null 2>&1; then
    dockerd >"$work/dockerd.log" 2>&1 &
    started_dockerd=$!
    for _ in $(seq 60); do docker info >/dev/null 2>&1 && break; sleep 0.5; done
    docker info >/dev/null 2>&1 || { tail "$work/dockerd.log" >&2; exit 1; }
fi
if [[ -n "$started_dockerd" ]]; then engine="started, pid $started_dockerd"; else engine="already running"; fi
done_step "docker engine ($engine)"

step "base image $base_image"
docker/base-image.sh "$base_image"
done_step "base image"

step "wheels (host: $("$python" --version))"
# A stale build/lib would put deleted modules back into the jde-nav wheel.
rm -rf build/lib build/bdist.* build/wheels/jde_nav-*.whl build/app
"$python" -m pip wheel -q . -w build/wheels
# jde-nav's own wheel apart from its dependencies': the image installs the dependencies in a
# layer of their own, which the engine's build cache keeps while they do not change.
mkdir -p build/app && mv build/wheels/jde_nav-*.whl build/app/
done_step "wheels"

port="$("$python" -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')"

step "host tools and credentials (jde secrets)"
# The host's own jde / jde-ctl come from the wheels just built (no network, no system packages).
"$python" -m venv "$work/venv"
"$work/venv/bin/pip" install -q --no-index --find-links build/wheels --find-links build/app \
    jde-nav
"$work/venv/bin/jde" secrets "$work/secrets" >/dev/null
[[ "$scheme" == tls ]] && scripts/make-certs.sh "$tls_dir" >/dev/null
done_step "host tools and credentials${JDE_VERIFY_TLS:+ and certificates}"

step "image $image"
compose build -q router
done_step "image build"

step "docker-compose up (router on $scheme/127.0.0.1:$port)"
compose_up=1
compose up -d --no-build
services=($(compose config --services))
deadline=$((SECONDS + health_timeout))
while :; do
    unhealthy=()
    for service in "${services[@]}"; do
        id="$(compose ps -q "$service")"
        health="$(docker inspect --format '{{if .State.Health}}{{.State.Health.Status}}{{else}}{{.State.Status}}{{end}}' "$id" 2>/dev/null || echo missing)"
        [[ "$health" == healthy ]] || unhealthy+=("$service=$health")
    done
    (( ${#unhealthy[@]} == 0 )) && break
    if (( SECONDS > deadline )); then
        echo "verify.sh: not healthy after ${health_timeout} s: ${unhealthy[*]}" >&2; exit 1
    fi
    sleep 1
done
done_step "stack healthy (${#services[@]} services)"
# What the engine made of the real-time priority: each process that wanted it says once
# whether it was refused (the default compose.yaml asks the engine for no rtprio limit).
refusals="$(compose logs --no-color 2>&1 | grep -c 'real-time priority .* refused' || true)"
echo "   real-time priority refused in $refusals process(es), each at the normal priority"

step "goal ${goal[*]} from the host"
router="$scheme/127.0.0.1:$port"
ctl=("$work/venv/bin/jde-ctl")
as_role() {  # run a command with a role's credentials file (by path, as the containers do)
    local role="$1"; shift
    JDE_ZENOH_CREDENTIALS="$work/secrets/$role.env" "$@"
}
if timeout 30 env -u JDE_ZENOH_USER -u JDE_ZENOH_PASSWORD -u JDE_ZENOH_CREDENTIALS \
        "${ctl[@]}" status \
        --router "$router" >/dev/null 2>&1; then
    echo "verify.sh: a client without credentials was let in" >&2; exit 1
fi
as_role operator timeout "$((goal_timeout + 30))" "${ctl[@]}" goal "${goal[@]}" --wait \
    --timeout "$goal_timeout" --router "$router"
done_step "goal reached (unauthenticated client refused)"

step "no password${JDE_VERIFY_TLS:+ nor TLS key} in the environment of any container process"
# Every generated password, as fixed strings for grep (in the private work directory).
grep -h '^JDE_ZENOH_PASSWORD=' "$work"/secrets/*.env | cut -d= -f2- >"$work/passwords"
(( $(wc -l <"$work/passwords") >= ${#services[@]} )) || {
    echo "verify.sh: fewer passwords in the secrets than services" >&2; exit 1; }
if [[ "$scheme" == tls ]]; then
    # The router's private key as it could leak: its PEM lines, or base64 of the whole file.
    grep -v -e '^-----' -e '^$' "$tls_dir/router.key" >"$work/tls-key"
    base64 -w0 "$tls_dir/router.key" >>"$work/tls-key"; echo >>"$work/tls-key"
    cat "$work/tls-key" >>"$work/passwords"
fi
for service in "${services[@]}"; do
    case "$service" in
        router) program=router.py ;;
        runtime) program=jde-runtime ;;
        sim) program=jde-sim ;;
        *) program=jde-schema ;;
    esac
    # Each process of the container but this shell: "== PID OWNER CMDLINE", then its environ,
    # read once as root and once as jde: without CAP_SYS_PTRACE (not granted by the engines)
    # root cannot read the environ of jde's processes, only of its own.
    dump="$(for user in root jde; do
        compose exec -T --user "$user" "$service" sh -c 'for p in /proc/[0-9]*; do
            [ "${p#/proc/}" = $$ ] && continue
            printf "== %s %s %s\n" "${p#/proc/}" "$(stat -c %U "$p")" \
                "$(tr "\0" " " <"$p/cmdline")"
            tr "\0" "\n" <"$p/environ"; echo; done 2>/dev/null'
    done)"
    if grep -qF -f "$work/passwords" <<<"$dump"; then
        echo "verify.sh: a password is in the environment of a process of $service" >&2; exit 1
    fi
    # Controls: the service's own process (running as jde) was read, and its environment
    # names the credentials file, which holds a password the same grep finds.
    awk -v program="$program" '/^== /{ours = index($0, program) > 0 && $3 == "jde"; next}
        ours && /^JDE_ZENOH_CREDENTIALS=\/run\/jde\/credentials.env$/{found = 1}
        END{exit !found}' <<<"$dump" || {
        echo "verify.sh: $service: no $program process of user jde with JDE_ZENOH_CREDENTIALS" \
            "in its environment (was /proc read?)" >&2; exit 1; }
    file="$(compose exec -T --user jde "$service" sh -c \
        'stat -c "%a %U" /run/jde/credentials.env; cat /run/jde/credentials.env')"
    [[ "$(head -1 <<<"$file")" == "600 jde" ]] && grep -qF -f "$work/passwords" <<<"$file" || {
        echo "verify.sh: $service: /run/jde/credentials.env is not jde's 0600 password file" >&2
        exit 1; }
    if [[ "$scheme" == tls && "$service" == router ]]; then
        # Controls: the router was told its key by path, and that 0600 copy of jde holds it.
        awk '/^== /{ours = index($0, "router.py") > 0 && $3 == "jde"; next}
            ours && /^JDE_TLS_KEY=\/run\/jde\/tls.key$/{found = 1} END{exit !found}' \
            <<<"$dump" || { echo "verify.sh: router.py has no JDE_TLS_KEY path" >&2; exit 1; }
        file="$(compose exec -T --user jde router sh -c \
            'stat -c "%a %U" /run/jde/tls.key; cat /run/jde/tls.key')"
        [[ "$(head -1 <<<"$file")" == "600 jde" ]] && grep -qF -f "$work/tls-key" <<<"$file" || {
            echo "verify.sh: router: /run/jde/tls.key is not jde's 0600 copy of the key" >&2
            exit 1; }
    fi
done
done_step "no password${JDE_VERIFY_TLS:+ nor TLS key} in any environment (${#services[@]} containers; each one's file holds it)"

step "status"
as_role observer timeout 30 "${ctl[@]}" status --router "$router" || true
done_step "status"
