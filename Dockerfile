# One image for every process of the jde-nav stack (see compose.yaml and docker/README.md).
#
#   docker build -t jde-nav .                                   # public Python image, pip online
#   docker build --build-arg BASE_IMAGE=jde-nav-base:bookworm -t jde-nav .   # any Debian/Python
#
# BASE_IMAGE needs python3 (>= 3.11) with the venv module. When build/wheels/ holds wheels of
# jde-nav and all its dependencies (`pip wheel . -w build/wheels`), the build installs them
# with --no-index and needs no network at all; otherwise pip installs from the index.
ARG BASE_IMAGE=python:3.11-slim-bookworm

FROM ${BASE_IMAGE} AS build
# Lets docker/verify.sh remove this stage's image afterwards.
LABEL jde-nav.stage=build
COPY . /src
RUN python3 -m venv /opt/jde \
 && if ls /src/build/wheels/*.whl >/dev/null 2>&1; then \
        /opt/jde/bin/pip install --no-cache-dir --no-index --find-links /src/build/wheels jde-nav; \
    else \
        /opt/jde/bin/pip install --no-cache-dir /src; \
    fi \
 && mkdir -p /opt/jde/docker && cp /src/docker/router.py /src/docker/healthcheck.py /opt/jde/docker/ \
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
USER jde
CMD ["jde-runtime", "--help"]
