# N PX4 SITL vehicles (headless SIH, no Gazebo) plus gcs flying a plan against them.
#
#   GCS_PLAN=./demo-out/plan PX4_IMAGE=<your PX4 SITL image> docker compose up
#
# PX4 SITL instance N (px4 -i N) sends its onboard/API MAVLink link to 127.0.0.1:14540+N with
# system id N+1 (no partner address is configured), so the PX4 containers share the gcs
# container's network namespace and gcs listens on 14540..14541 there (`--sitl 2`). Build or pull a PX4 SITL image
# yourself (see docs/sitl.md): this repository ships no SITL build scripts. Add vehicles by
# copying a px4-N service with the next instance number and raising `--sitl`.
x-px4: &px4
  image: ${PX4_IMAGE:-px4-sitl:latest}
  env_file: docker/px4-sih.env
  network_mode: "service:gcs"
  depends_on: [gcs]
  restart: "no"

services:
  gcs:
    build:
      context: .
      dockerfile: docker/Dockerfile
    image: gcs:latest
    command: ["fly", "/plan", "--sitl", "2", "--report-dir", "/plan/flight", "--quiet"]
    volumes:
      - ${GCS_PLAN:-./demo-out/plan}:/plan

  px4-0:
    <<: *px4
    command: ["/bin/sh", "-c", "px4 -i 0 -d"]
    environment:
      PX4_INSTANCE: "0"

  px4-1:
    <<: *px4
    command: ["/bin/sh", "-c", "px4 -i 1 -d"]
    environment:
      PX4_INSTANCE: "1"
