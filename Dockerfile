# One image for every process of the jde-nav stack (see compose.yaml and docker/README.md).
#
#   docker build -t jde-nav .                                   # public Python image, pip online
#   docker build --build-arg BASE_IMAGE=jde-nav-base:bookworm -t jde-nav .   # any Debian/Python
#
# BASE_IMAGE needs python3 (>= 3.11) with the venv module. When build/wheels/ holds wheels of
# every dependency and build/app/ the wheel of jde-nav (`pip wheel . -w build/wheels`, then
# jde_nav-*.whl moved to build/app/, as docker/verify.sh does), the build installs them with
# --no-index and needs no network at all; otherwise pip installs from the index.
ARG BASE_IMAGE=python:3.11-slim-bookworm

FROM ${BASE_IMAGE} AS build
# Lets docker/verify.sh find this stage's images (its build cache) afterwards.
LABEL jde-nav.stage=build
# The dependencies first, in a layer of their own keyed by pyproject.toml and the dependency
# wheels only: a rebuild after a change of the sources starts below it. (The wheels land
# beside pyproject.toml; the wildcard lets the build go on when there is no build/wheels/.)
COPY pyproject.toml docker/install_deps.py build/wheel[s] /src/deps/
RUN python3 -m venv /opt/jde \
 && /opt/jde/bin/python /src/deps/install_deps.py /src/deps/pyproject.toml /src/deps
COPY . /src
RUN if ls /src/build/app/jde_nav-*.whl >/dev/null 2>&1; then \
        /opt/jde/bin/pip install --no-cache-dir --no-index --no-deps /src/build/app/jde_nav-*.whl; \
    else \
        /opt/jde/bin/pip install --no-cache-dir --no-deps /src; \
    fi \
 && mkdir -p /opt/jde/docker && cp /src/docker/router.py /src/docker/healthcheck.py /src/docker/entrypoint.py \
    /opt/jde/docker/ \
 && NUMBA_CACHE_DIR=/opt/jde/numba-cache /opt/jde/bin/python /src/docker/warm_numba.py

FROM ${BASE_IMAGE}
COPY --from=build /opt/jde /opt/jde
ENV PATH=/opt/jde/bin:$PATH \
    PYTHONUNBUFFERED=1 \
    NUMBA_CACHE_DIR=/opt/jde/numba-cache \
    MALLOC_ARENA_MAX=2 \
    JDE_ROUTER=tcp/router:7447 \
    JDE_ROBOT=robot
# The Navigation schema writes its run traces under its trace_dir (relative to the cwd).
WORKDIR /var/lib/jde
# traces/ exists in the image so a named volume mounted there starts owned by jde.
RUN useradd --system --home-dir /var/lib/jde jde \
 && mkdir -p /var/lib/jde/traces && chown -R jde /var/lib/jde /opt/jde/numba-cache
# The container starts as root only for docker/entrypoint.py, which copies the Compose secrets
# (/run/secrets/, readable by root alone) to 0600 files owned by jde and runs every command as
# jde: no service ever runs as root, no password is ever in an environment.
ENTRYPOINT ["/opt/jde/bin/python", "/opt/jde/docker/entrypoint.py"]
CMD ["jde-runtime", "--help"]
