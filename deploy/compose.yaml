# One host: the four services, each in its own container, over iceoryx2 shared memory across
# containers (one /dev/shm and one /tmp/iceoryx2 shared by all, the same uid everywhere).
#
#   deploy/build-image.sh                      # or: docker build -f deploy/Dockerfile -t hexa:local .
#   HEXA_LOG_DIR=$PWD/runs/compose docker-compose -f deploy/compose.yaml up
#
# The plant flies the scenario in real time and exits when it ends; `docker-compose down`
# then stops the others (SIGTERM: each exits 0, the logger closes its MCAP file first).
# Variables: HEXA_IMAGE (hexa:local), HEXA_SCENARIO (in the image), HEXA_LOG_DIR (./runs).

x-service: &service
  image: ${HEXA_IMAGE:-hexa:local}
  build: { context: .., dockerfile: deploy/Dockerfile }
  user: "10001:10001"
  restart: "no"
  init: false
  volumes:
    - shm:/dev/shm
    - iox:/tmp/iceoryx2
  network_mode: none

services:
  logger:
    <<: *service
    command: ["logger", "--out", "/log/log.mcap", "--config", "/etc/hexa/services/default.toml",
              "--scenario", "${HEXA_SCENARIO:-/etc/hexa/scenarios/paper-sim.toml}"]
    volumes:
      - shm:/dev/shm
      - iox:/tmp/iceoryx2
      - ${HEXA_LOG_DIR:-./runs}:/log
  controller:
    <<: *service
    command: ["controller", "--scenario", "${HEXA_SCENARIO:-/etc/hexa/scenarios/paper-sim.toml}",
              "--config", "/etc/hexa/services/default.toml"]
    depends_on: [logger]
  obstacle-gen:
    <<: *service
    command: ["obstacle-gen", "--scenario", "${HEXA_SCENARIO:-/etc/hexa/scenarios/paper-sim.toml}",
              "--config", "/etc/hexa/services/default.toml"]
    depends_on: [logger]
  plant-sim:
    <<: *service
    command: ["plant-sim", "--scenario", "${HEXA_SCENARIO:-/etc/hexa/scenarios/paper-sim.toml}",
              "--config", "/etc/hexa/services/default.toml"]
    depends_on: [controller, obstacle-gen]


volumes:
  # Docker's default /dev/shm is 64 MB per container and private: one tmpfs shared by all.
  shm:
    driver_opts: { type: tmpfs, device: tmpfs, o: "size=268435456,mode=1777" }
  iox:
    driver_opts: { type: tmpfs, device: tmpfs, o: "size=16777216,mode=1777" }
