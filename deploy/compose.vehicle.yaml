# A vehicle flown through MAVLink, as on a real drone: the companion computer runs the
# vehicle-link, the controller, obstacle-gen and a logger over iceoryx2, talks MAVLink 2 to the
# flight controller, and is bridged to the ground over Zenoh (QUIC, mutual TLS, the router's
# ACL) so the ground station records and watches the flight.
#
#   deploy/build-image.sh
#   HEXA_CERTS=$(mktemp -d) deploy/certs.sh "$HEXA_CERTS"      # or your own CA (docs/deployment.md)
#   HEXA_CERTS=... HEXA_LOG_DIR=$PWD/runs/vehicle docker-compose -f deploy/compose.vehicle.yaml up
#
# Here the flight controller is the `plant-sim` container: the plant as a simulated PX4
# (`plant-sim --mavlink`), on a network of its own with the vehicle-link (the UART of a real
# companion computer; give vehicle-link `--mavlink serial:/dev/ttyAMA0:921600` and a
# `devices:` entry instead). It flies the scenario in real time and exits at its end; the air
# log (air.mcap) has every topic, the ground log (ground.mcap) what the air bridge sends down.
# Variables: HEXA_IMAGE (hexa:local), HEXA_SCENARIO (in the image), HEXA_LOG_DIR (./runs),
# HEXA_CERTS (required).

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

x-scenario: &scenario ${HEXA_SCENARIO:-/etc/hexa/scenarios/paper-sim.toml}

services:
  # The air host's shared memory. Holds the IPC namespace and /dev/shm (256 MB; Docker's default is
  # 64 MB) the services of that host join, and does nothing else, so it never needs
  # restarting: a restarted service joins the same shared memory.
  air-shm:
    <<: *service
    command: ["bus", "hold"]
    # Never restarted: a new holder would be a new IPC namespace, splitting the host.
    restart: "no"
    volumes: [air-iox:/tmp/iceoryx2]
    ipc: shareable
    shm_size: 268435456
    network_mode: none
  # The ground host's shared memory. Holds the IPC namespace and /dev/shm (256 MB; Docker's default is
  # 64 MB) the services of that host join, and does nothing else, so it never needs
  # restarting: a restarted service joins the same shared memory.
  ground-shm:
    <<: *service
    command: ["bus", "hold"]
    # Never restarted: a new holder would be a new IPC namespace, splitting the host.
    restart: "no"
    volumes: [ground-iox:/tmp/iceoryx2]
    ipc: shareable
    shm_size: 268435456
    network_mode: none
  # The flight controller (a simulated PX4). Its true state and health go on the companion's
  # bus too, for the log's metrics: a real flight controller has no true state to give.
  plant-sim:
    <<: *service
    # The vehicle: never restarted, a new plant would be a new flight from the start.
    restart: "no"
    command: ["plant-sim", "--scenario", *scenario, "--config", "/etc/hexa/services/default.toml",
              "--mavlink", "udpout:vehicle-link:14540"]
    volumes: [air-iox:/tmp/iceoryx2]
    ipc: "service:air-shm"
    networks: [fcu]
    depends_on: [air-shm, vehicle-link]

  # The companion computer.
  vehicle-link:
    <<: *service
    command: ["vehicle-link", "--scenario", *scenario, "--config", "/etc/hexa/services/default.toml",
              "--mavlink", "udpin:0.0.0.0:14540", "--arm", "--offboard", "--time-origin", "boot"]
    volumes: [air-iox:/tmp/iceoryx2]
    ipc: "service:air-shm"
    networks: [fcu]
    depends_on: [air-shm, air-logger, controller, obstacle-gen]
  controller:
    <<: *service
    command: ["controller", "--scenario", *scenario, "--config", "/etc/hexa/services/default.toml"]
    volumes: [air-iox:/tmp/iceoryx2]
    ipc: "service:air-shm"
    network_mode: none
    depends_on: [air-shm, air-logger]
  obstacle-gen:
    <<: *service
    command: ["obstacle-gen", "--scenario", *scenario, "--config", "/etc/hexa/services/default.toml"]
    volumes: [air-iox:/tmp/iceoryx2]
    ipc: "service:air-shm"
    network_mode: none
    depends_on: [air-shm, air-logger]
  air-logger:
    <<: *service
    ipc: "service:air-shm"
    depends_on: [air-shm]
    command: ["logger", "--out", "/log/air.mcap", "--config", "/etc/hexa/services/default.toml",
              "--scenario", *scenario]
    volumes: [air-iox:/tmp/iceoryx2, "${HEXA_LOG_DIR:-./runs}:/log"]
    network_mode: none
  air-bridge:
    <<: *service
    command: ["bridge", "--node", "air-bridge", "--scenario", *scenario,
              "--config", "/etc/hexa/bridge/air-vehicle.toml"]
    volumes: [air-iox:/tmp/iceoryx2, "${HEXA_CERTS:?HEXA_CERTS: the folder deploy/certs.sh wrote}/air:/etc/hexa/certs:ro"]
    ipc: "service:air-shm"
    networks: [air]
    depends_on: [air-shm, router, air-logger]

  # The ground station.
  router:
    <<: *service
    init: true
    # The audit trail on stderr (`docker logs`): refused handshakes (WARN) and identities that
    # match no ACL subject (INFO). Each ACL decision is at TRACE, allowed ones included (a
    # line per message routed): raise that target to `trace` only while investigating.
    environment:
      RUST_LOG: "warn,zenoh::net::routing::interceptor::access_control=info"
    command: ["bus", "router", "--listen", "quic/0.0.0.0:7447",
              "--zenoh-config", "/etc/hexa/zenoh/router.json5"]
    volumes: ["${HEXA_CERTS}/router:/etc/hexa/certs:ro"]
    networks: [air, ground]
  ground-bridge:
    <<: *service
    command: ["bridge", "--node", "ground-bridge", "--config", "/etc/hexa/bridge/ground-ctl-onboard.toml"]
    volumes: [ground-iox:/tmp/iceoryx2, "${HEXA_CERTS}/ground:/etc/hexa/certs:ro"]
    ipc: "service:ground-shm"
    networks: [ground]
    depends_on: [ground-shm, router, logger]
  # The live view on the ground (Foxglove WebSocket), from the ground's shared memory: open
  # ws://localhost:8765 in Foxglove. Published on the host's loopback only; HEXA_VIEWER_PUBLISH
  # (127.0.0.1:8765) moves it.
  viewer:
    <<: *service
    command: ["viewer", "--listen", "0.0.0.0:8765", "--config", "/etc/hexa/services/default.toml",
              "--scenario", *scenario]
    volumes: [ground-iox:/tmp/iceoryx2]
    ipc: "service:ground-shm"
    network_mode: bridge
    ports: ["${HEXA_VIEWER_PUBLISH:-127.0.0.1:8765}:8765"]
    depends_on: [ground-shm, logger]
  logger:
    <<: *service
    ipc: "service:ground-shm"
    depends_on: [ground-shm]
    command: ["logger", "--out", "/log/ground.mcap", "--config", "/etc/hexa/services/default.toml",
              "--scenario", *scenario]
    volumes: [ground-iox:/tmp/iceoryx2, "${HEXA_LOG_DIR:-./runs}:/log"]
    network_mode: none

networks:
  fcu:
    internal: true
  air:
    internal: true
  ground:
    internal: true

volumes:
  air-iox: {}
  ground-iox: {}
