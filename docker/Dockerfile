# gcs ground-control image: `gcs fly` against SITL vehicles on the compose network.
FROM python:3.11-slim
WORKDIR /opt/gcs
COPY pyproject.toml README.md ./
COPY gcs ./gcs
RUN pip install --no-cache-dir .
ENTRYPOINT ["gcs"]
CMD ["--help"]
