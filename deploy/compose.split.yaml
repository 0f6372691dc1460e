# Ground and air: two hosts on separate networks joined only through our Zenoh router
# (`hexa bus router`, TLS with mutual authentication, an ACL by certificate identity).
# Within a host the services share memory (iceoryx2); a bridge per host forwards the topics
# that cross. The controller runs on the ground or onboard: choose with an env file —
# same image, same binaries, only configuration differs:
#
#   deploy/certs.sh deploy/certs                               # test certificates (never commit)
#   HEXA_CERTS=$PWD/deploy/certs HEXA_LOG_DIR=$PWD/runs/split \
#     docker-compose -f deploy/compose.split.yaml --env-file deploy/split-ground.env up
#   (or --env-file deploy/split-onboard.env)
#
# Logs: ground.mcap (the ground logger: everything that reaches the ground) and air.mcap (the
# onboard flight recorder: what the vehicle saw, also during a link loss).
# On two real machines, run the air services on the vehicle and the router and ground services
# on the ground station, each side's bridge pointing at the router's address (README).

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
  router:
    <<: *service
    # A real init as PID 1: glibc's abort() cannot kill PID 1 and would show as SIGSEGV (139).
    init: true
    # The audit trail on stderr (`docker logs`): refused handshakes (WARN) and identities that
    # match no ACL subject (INFO). Each ACL decision is at TRACE, allowed ones included (a
    # line per message routed): raise that target to `trace` only while investigating.
    environment:
      RUST_LOG: "warn,zenoh::net::routing::interceptor::access_control=info"
    command: ["bus", "router", "--listen", "quic/0.0.0.0:7447",
              "--zenoh-config", "/etc/hexa/zenoh/router.json5"]
    volumes: ["${HEXA_CERTS:?HEXA_CERTS: the folder deploy/certs.sh wrote}/router:/etc/hexa/certs:ro"]
    networks: [air, ground]

  # ---- air: the vehicle -------------------------------------------------------------------
  air-bridge:
    <<: *service
    command: ["bridge", "--node", "air-bridge", "--scenario", *scenario,
              "--config", "/etc/hexa/bridge/air-ctl-${HEXA_CONTROLLER:-ground}.toml"]
    volumes: [air-iox:/tmp/iceoryx2, "${HEXA_CERTS}/air:/etc/hexa/certs:ro"]
    ipc: "service:air-shm"
    networks: [air]
    depends_on: [air-shm, router, air-logger]
  air-logger:
    <<: *service
    ipc: "service:air-shm"
    depends_on: [air-shm]
    command: ["logger", "--out", "/log/air.mcap", "--config", "/etc/hexa/services/default.toml",
              "--scenario", *scenario]
    volumes: [air-iox:/tmp/iceoryx2, "${HEXA_LOG_DIR:-./runs}:/log"]
    network_mode: none
  plant-sim:
    <<: *service
    # The vehicle: never restarted, a new plant would be a new flight from the start.
    restart: "no"
    command: ["plant-sim", "--scenario", *scenario, "--config", "/etc/hexa/services/default.toml"]
    volumes: [air-iox:/tmp/iceoryx2]
    ipc: "service:air-shm"
    network_mode: none
    depends_on: [air-shm, air-bridge, air-logger, controller, ground-bridge]

  # ---- the controller: on the host HEXA_CONTROLLER_HOST (ground or air) ---------------------
  controller:
    <<: *service
    command: ["controller", "--scenario", *scenario, "--config", "/etc/hexa/services/default.toml"]
    volumes: ["${HEXA_CONTROLLER_HOST:-ground}-iox:/tmp/iceoryx2"]
    ipc: "service:${HEXA_CONTROLLER_IPC:-ground-shm}"
    network_mode: none
    depends_on: [air-shm, ground-shm, logger, air-logger]

  # ---- ground: the ground station ---------------------------------------------------------
  ground-bridge:
    <<: *service
    command: ["bridge", "--node", "ground-bridge",
              "--config", "/etc/hexa/bridge/ground-ctl-${HEXA_CONTROLLER:-ground}.toml"]
    volumes: [ground-iox:/tmp/iceoryx2, "${HEXA_CERTS}/ground:/etc/hexa/certs:ro"]
    ipc: "service:ground-shm"
    networks: [ground]
    depends_on: [ground-shm, router, logger]
  obstacle-gen:
    <<: *service
    command: ["obstacle-gen", "--scenario", *scenario, "--config", "/etc/hexa/services/default.toml"]
    volumes: [ground-iox:/tmp/iceoryx2]
    ipc: "service:ground-shm"
    network_mode: none
    depends_on: [ground-shm, logger]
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
  air:
    internal: true
  ground:
    internal: true

volumes:
  air-iox: {}
  ground-iox: {}
