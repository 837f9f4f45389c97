# gcs in containers; docs/docker.md says more. Works with Compose v2 (`docker compose`) and
# v1.29 (`docker-compose`). Nothing here is pulled from a registry except PX4_IMAGE (px4 profile).
#
# sim profile: one container per simulated vehicle (`gcs sim --count 1`, its own system id and
# pad) and a gcs container that records the scripted pilot's flights, plans them and flies the
# plan, all over real UDP on the compose network; results in the `data` volume.
#
#   docker compose --profile sim build
#   GCS_SPEEDUP=4 docker compose --profile sim up --abort-on-container-exit --exit-code-from gcs
#
# px4 profile: PX4 SIH SITL instances from your own image, each booted on its pad from the plan,
# and gcs flying that plan (not run by the tests: no PX4 image ships with gcs).
#
#   GCS_PLAN=./demo-out/plan PX4_IMAGE=<your PX4 SITL image> docker compose --profile px4 up
#
# A third vehicle: copy vehicle-2 as vehicle-3 (--sysid 3, --base-port 14542, its own --home)
# and set GCS_VEHICLES=3 and a third route in GCS_ROUTES; a third PX4 instance: copy px4-1 as
# px4-2 (instance 2) and set GCS_PX4_VEHICLES=3.

x-gcs-image: &gcs-image
  image: ${GCS_IMAGE:-gcs:latest}
  build:
    context: .
    dockerfile: docker/Dockerfile
    args:
      BASE_IMAGE: ${GCS_BASE_IMAGE:-python:3.11-slim}
      PIP_INDEX_URL: ${PIP_INDEX_URL:-}
      PIP_EXTRA_INDEX_URL: ${PIP_EXTRA_INDEX_URL:-}

# A simulated vehicle streams to the gcs container (name `gcs` on the compose network) at UDP
# port 14540 + sysid - 1, like PX4 SITL instance sysid - 1 does on one machine. --gcs-port 0:
# no second stream to 14550, nothing listens there.
x-vehicle: &vehicle
  <<: *gcs-image
  profiles: ["sim"]
  depends_on: [gcs]
  volumes: ["data:/data"]
  restart: "no"

# PX4 SITL instance I sends its API link to 127.0.0.1:14540+I with system id I+1, so the PX4
# containers share the network namespace of gcs-px4, which listens on 14540.. (`--sitl N`).
x-px4: &px4
  image: ${PX4_IMAGE:-px4-sitl:latest}
  profiles: ["px4"]
  env_file: docker/px4-sih.env
  network_mode: "service:gcs-px4"
  depends_on:
    gcs-px4:
      condition: service_started
    px4-homes:
      condition: service_completed_successfully
  volumes: ["px4-homes:/homes:ro"]
  entrypoint: ["/bin/sh", "-c"]
  restart: "no"

services:
  gcs:
    <<: *gcs-image
    profiles: ["sim"]
    entrypoint: ["gcs-sim-flow"]
    environment:
      GCS_VEHICLES: "2"
      GCS_SPEEDUP: ${GCS_SPEEDUP:-1}
      GCS_FLOW: ${GCS_FLOW:-all}
      GCS_PLAN_ARGS: ${GCS_PLAN_ARGS:-}
      GCS_FLY_ARGS: ${GCS_FLY_ARGS:-}
      GCS_ROUTES: ${GCS_ROUTES:-0,0,5 0,30,5 0,0,5|-20,14,5 0,30,5 0,0,5}
    volumes: ["data:/data"]
    restart: "no"

  vehicle-1:
    <<: *vehicle
    command: ["sim", "--count", "1", "--sysid", "1", "--target-host", "gcs",
              "--base-port", "14540", "--gcs-port", "0",
              "--home", "${GCS_HOME_1:-47.397742,8.545594,488}",
              "--speedup", "${GCS_SPEEDUP:-1}", "--seed", "1", "--truth-dir", "/data/truth"]

  vehicle-2:
    <<: *vehicle
    command: ["sim", "--count", "1", "--sysid", "2", "--target-host", "gcs",
              "--base-port", "14541", "--gcs-port", "0",
              "--home", "${GCS_HOME_2:-47.397742,8.54572646,488}",
              "--speedup", "${GCS_SPEEDUP:-1}", "--seed", "2", "--truth-dir", "/data/truth"]

  # Writes /homes/px4-I.env (PX4_HOME_LAT/LON/ALT of the plan's vehicle I) for the PX4 services.
  px4-homes:
    <<: *gcs-image
    profiles: ["px4"]
    entrypoint: ["gcs-px4-homes", "/plan", "/homes"]
    volumes: ["${GCS_PLAN:-./demo-out/plan}:/plan:ro", "px4-homes:/homes"]
    restart: "no"

  gcs-px4:
    <<: *gcs-image
    profiles: ["px4"]
    command: ["fly", "/plan", "--sitl", "${GCS_PX4_VEHICLES:-2}", "--report-dir", "/data/flight",
              "--quiet"]
    volumes: ["${GCS_PLAN:-./demo-out/plan}:/plan:ro", "data:/data"]
    restart: "no"

  px4-0:
    <<: *px4
    command: [". /homes/px4-0.env && exec ${PX4_CMD:-px4} -i 0 -d"]

  px4-1:
    <<: *px4
    command: [". /homes/px4-1.env && exec ${PX4_CMD:-px4} -i 1 -d"]

volumes:
  data:
  px4-homes:
