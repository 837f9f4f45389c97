# N PX4 SITL vehicles (headless SIH, no Gazebo) plus gcs flying a plan against them.
#
#   GCS_PLAN=./demo-out/plan PX4_IMAGE=<your PX4 SITL image> docker compose up
#
# PX4 SITL instance N (px4 -i N) sends its onboard/API MAVLink link to UDP 14540+N with system
# id N+1; the gcs container listens on 14540..14541 (`--sitl 2`). Build or pull a PX4 SITL image
# yourself (see docs/sitl.md): this repository ships no SITL build scripts. Add vehicles by
# copying a px4-N service with the next instance number and raising `--sitl`.
x-px4: &px4
  image: ${PX4_IMAGE:-px4-sitl:latest}
  env_file: docker/px4-sih.env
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
    expose:
      - "14540/udp"
      - "14541/udp"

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
