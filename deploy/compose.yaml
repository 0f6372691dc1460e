# One host: the four services, each in its own container, over iceoryx2 shared memory across
# containers: one IPC namespace and /dev/shm (the `shm` holder's, 256 MB) and one /tmp/iceoryx2
# volume shared by all, the same uid everywhere. A service that dies of a fault is restarted
# by Docker into the same shared memory.
#
#   deploy/build-image.sh                      # or: docker build -f deploy/Dockerfile -t hexa:local .
#   HEXA_LOG_DIR=$PWD/runs/compose docker-compose -f deploy/compose.yaml up
#   # or supervised from the host (a `docker kill`ed container is started again):
#   HEXA_LOG_DIR=$PWD/runs/compose hexa deploy up -f deploy/compose.yaml --exit-with plant-sim
#
# The plant flies the scenario in real time and exits when it ends; `docker-compose down`
# then stops the others (SIGTERM: each exits 0, the logger closes its MCAP file first).
# Variables: HEXA_IMAGE (hexa:local), HEXA_SCENARIO (in the image), HEXA_LOG_DIR (./runs),
# HEXA_VIEWER_PUBLISH (127.0.0.1:8765: where the live view is published on the host).

x-service: &service
  image: ${HEXA_IMAGE:-hexa:local}
  build: { context: .., dockerfile: deploy/Dockerfile }
  user: "10001:10001"
  # Restarted by Docker when the process dies of a fault (a crash, an OOM kill, a signal):
  # `docker kill` and `docker stop` are an operator's stop and leave it down (Docker's rule);
  # under `hexa deploy up` a container stopped so with a non-zero status is started again.
  restart: on-failure
  # Hardening: no privilege gain, no capabilities, a read-only root file system (the services
  # write only their volumes and the shared memory).
  security_opt: ["no-new-privileges:true"]
  cap_drop: [ALL]
  read_only: true
  init: false
  volumes:
    - iox:/tmp/iceoryx2
  network_mode: none
  # The holder's IPC namespace and /dev/shm (shared tmpfs volumes mounted by containers that
  # start together sometimes left them on different file systems: UnableToGenerateUniqueNodeId).
  ipc: "service:shm"
  depends_on: [shm]

services:
  # The host's shared memory.
  # Holds the IPC namespace and /dev/shm (256 MB; Docker's default is 64 MB) every service on
  # this host joins, and does nothing else, so it never needs restarting: a restarted service
  # joins the same shared memory (a restarted holder would start a new one).
  shm:
    <<: *service
    depends_on: []
    command: ["bus", "hold"]
    # Never restarted: a new holder would be a new IPC namespace, splitting the host.
    restart: "no"
    ipc: shareable
    shm_size: 268435456
    network_mode: none
  logger:
    <<: *service
    command: ["logger", "--out", "/log/log.mcap", "--config", "/etc/hexa/services/default.toml",
              "--scenario", "${HEXA_SCENARIO:-/etc/hexa/scenarios/paper-sim.toml}"]
    volumes:
      - iox:/tmp/iceoryx2
      - ${HEXA_LOG_DIR:-./runs}:/log
  controller:
    <<: *service
    command: ["controller", "--scenario", "${HEXA_SCENARIO:-/etc/hexa/scenarios/paper-sim.toml}",
              "--config", "/etc/hexa/services/default.toml"]
    depends_on: [shm, logger]
  obstacle-gen:
    <<: *service
    command: ["obstacle-gen", "--scenario", "${HEXA_SCENARIO:-/etc/hexa/scenarios/paper-sim.toml}",
              "--config", "/etc/hexa/services/default.toml"]
    depends_on: [shm, logger]
  # The live view (Foxglove WebSocket): open ws://localhost:8765 in Foxglove. Published on the
  # host's loopback only; HEXA_VIEWER_PUBLISH (127.0.0.1:8765) moves it.
  viewer:
    <<: *service
    command: ["viewer", "--listen", "0.0.0.0:8765", "--config", "/etc/hexa/services/default.toml",
              "--scenario", "${HEXA_SCENARIO:-/etc/hexa/scenarios/paper-sim.toml}"]
    network_mode: bridge
    ports: ["${HEXA_VIEWER_PUBLISH:-127.0.0.1:8765}:8765"]
    depends_on: [shm, logger]
  plant-sim:
    <<: *service
    # The vehicle: never restarted, a new plant would be a new flight from the start.
    restart: "no"
    command: ["plant-sim", "--scenario", "${HEXA_SCENARIO:-/etc/hexa/scenarios/paper-sim.toml}",
              "--config", "/etc/hexa/services/default.toml"]
    depends_on: [shm, controller, obstacle-gen]


volumes:
  iox: {}
