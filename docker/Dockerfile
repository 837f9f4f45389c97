# The gcs image: gcs installed from the working tree into /opt/venv. The same image runs the
# ground station (`gcs fly`, `gcs pilot`, ...) and the simulated vehicles (`gcs sim`).
#
#   docker build -f docker/Dockerfile -t gcs:latest .                      # python:3.11-slim
#   docker build -f docker/Dockerfile --build-arg BASE_IMAGE=gcs-base:bookworm -t gcs:latest .
#
# BASE_IMAGE is any image with python3 >= 3.11 and its venv module (scripts/test-docker builds a
# local one from the distribution when no image registry is reachable). PIP_INDEX_URL and
# PIP_EXTRA_INDEX_URL, when given, say where pip gets gcs's dependencies; docker/pip/ca.pem, when
# present, is the certificate bundle pip trusts for them (scripts/test-docker copies the host
# pip's there).
ARG BASE_IMAGE=python:3.11-slim
FROM ${BASE_IMAGE}
ARG PIP_INDEX_URL
ARG PIP_EXTRA_INDEX_URL
# scripts/test-docker removes superseded builds of this image by this label.
LABEL org.opencontainers.image.title=gcs
ENV PATH=/opt/venv/bin:$PATH \
    PYTHONUNBUFFERED=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DEFAULT_TIMEOUT=180
COPY docker/pip/ /etc/gcs-pip/
RUN if [ -f /etc/gcs-pip/ca.pem ]; then printf '[global]\ncert = /etc/gcs-pip/ca.pem\n' \
        > /etc/pip.conf; fi
# Dependencies first, from pyproject.toml alone (stub package and readme), so that a change of
# the code or the README rebuilds only the last layers.
COPY pyproject.toml /src/
RUN python3 -m venv /opt/venv \
    && mkdir -p /src/gcs && touch /src/gcs/__init__.py /src/README.md \
    && pip install -q /src && pip uninstall -q -y gcs && rm -rf /src/gcs /src/build
COPY README.md /src/
COPY gcs /src/gcs
RUN pip install -q --no-deps /src && rm -rf /src/build && gcs --version
COPY docker/sim-flow /usr/local/bin/gcs-sim-flow
COPY docker/px4-homes /usr/local/bin/gcs-px4-homes
WORKDIR /data
ENTRYPOINT ["gcs"]
CMD ["--help"]
