# A fleet of 4 vehicles,
#   uav0, uav1, uav2, uav3,
# each on a network of its own, joined to the others and to the ground only through our Zenoh
# router (QUIC, mutual TLS, an ACL by certificate identity: deploy/zenoh/router-fleet.json5 lets
# each vehicle publish only its own keys). A vehicle is a container, as it would be a
# computer: `hexa vehicle` runs its bridge, its controller (onboard), a logger of its own and
# its plant as processes over the container's shared memory (iceoryx2), and starts again any
# of them that fails (the plant excepted: its end is the flight's). Its bridge sends its
# states, plans, telemetry and health out and brings the obstacles and the other vehicles'
# plans in. The ground runs one obstacle-gen and one logger for the fleet, as Zenoh clients of
# the router. The vehicle's own log (`<id>.mcap`) is complete when the link is not: what the
# ground's (`fleet.mcap`) misses while the router is down.
#
# Written by `hexa deploy fleet --vehicles 4`: edit that, not this file.
#
#   deploy/certs.sh deploy/certs ground uav0 uav1 uav2 uav3    # test certificates (never commit)
#   HEXA_CERTS=$PWD/deploy/certs HEXA_LOG_DIR=$PWD/runs/fleet \
#     docker-compose -f deploy/compose.fleet.yaml up
#   hexa export runs/fleet/fleet.mcap --csv runs/fleet/csv     # one folder per vehicle
#
# Each vehicle flies the scenario in real time, and its container exits when its plant's
# flight ends; `docker-compose down` stops the rest.

x-service: &service
  image: ${HEXA_IMAGE:-hexa:local}
  build: { context: .., dockerfile: deploy/Dockerfile }
  user: "10001:10001"
  # Restarted by Docker when the process dies of a fault; `docker kill`/`stop` leave it down
  # (under `hexa deploy up`, a container stopped so with a non-zero status is started again).
  restart: on-failure
  security_opt: ["no-new-privileges:true"]
  cap_drop: [ALL]
  read_only: true

x-scenario: &scenario ${HEXA_SCENARIO:-/etc/hexa/scenarios/swap-4.toml}

services:
  router:
    <<: *service
    init: true
    environment:
      RUST_LOG: "warn,zenoh::net::routing::interceptor::access_control=info"
    command: ["bus", "router", "--listen", "quic/0.0.0.0:7447",
              "--zenoh-config", "/etc/hexa/zenoh/router-fleet.json5"]
    volumes: ["${HEXA_CERTS:?HEXA_CERTS: the folder deploy/certs.sh wrote}/router:/etc/hexa/certs:ro"]
    networks: [ground, uav0, uav1, uav2, uav3]

  # ---- ground: one obstacle-gen and one logger for the fleet --------------------------------
  obstacle-gen:
    <<: *service
    command: ["obstacle-gen", "--scenario", *scenario, "--vehicle", "ground",
              "--transport", "zenoh", "--zenoh-config", "/etc/hexa/zenoh/client.json5"]
    volumes: ["${HEXA_CERTS}/ground:/etc/hexa/certs:ro"]
    networks: [ground]
    depends_on: [router]
  logger:
    <<: *service
    command: ["logger", "--out", "/log/fleet.mcap", "--scenario", *scenario, "--vehicle", "ground",
              "--transport", "zenoh", "--zenoh-config", "/etc/hexa/zenoh/client.json5"]
    volumes: ["${HEXA_CERTS}/ground:/etc/hexa/certs:ro", "${HEXA_LOG_DIR:-./runs}:/log"]
    networks: [ground]
    depends_on: [router]

  # ---- uav0 ---------------------------------------------------------------------------------
  uav0:
    <<: *service
    init: true
    # The vehicle (its supervisor restarts its services): a new container would be a new
    # flight from the start, so it is never restarted.
    restart: "no"
    command: ["vehicle", "--scenario", *scenario, "--vehicle", "uav0",
              "--config", "/etc/hexa/services/default.toml",
              "--bridge-config", "/etc/hexa/bridge/fleet-vehicle.toml", "--log", "/log/uav0.mcap"]
    volumes: ["${HEXA_CERTS}/uav0:/etc/hexa/certs:ro", "${HEXA_LOG_DIR:-./runs}:/log"]
    tmpfs: ["/tmp/iceoryx2:uid=10001,gid=10001,mode=0700"]
    shm_size: 268435456
    networks: [uav0]
    depends_on: [router, obstacle-gen, logger]

  # ---- uav1 ---------------------------------------------------------------------------------
  uav1:
    <<: *service
    init: true
    # The vehicle (its supervisor restarts its services): a new container would be a new
    # flight from the start, so it is never restarted.
    restart: "no"
    command: ["vehicle", "--scenario", *scenario, "--vehicle", "uav1",
              "--config", "/etc/hexa/services/default.toml",
              "--bridge-config", "/etc/hexa/bridge/fleet-vehicle.toml", "--log", "/log/uav1.mcap"]
    volumes: ["${HEXA_CERTS}/uav1:/etc/hexa/certs:ro", "${HEXA_LOG_DIR:-./runs}:/log"]
    tmpfs: ["/tmp/iceoryx2:uid=10001,gid=10001,mode=0700"]
    shm_size: 268435456
    networks: [uav1]
    depends_on: [router, obstacle-gen, logger]

  # ---- uav2 ---------------------------------------------------------------------------------
  uav2:
    <<: *service
    init: true
    # The vehicle (its supervisor restarts its services): a new container would be a new
    # flight from the start, so it is never restarted.
    restart: "no"
    command: ["vehicle", "--scenario", *scenario, "--vehicle", "uav2",
              "--config", "/etc/hexa/services/default.toml",
              "--bridge-config", "/etc/hexa/bridge/fleet-vehicle.toml", "--log", "/log/uav2.mcap"]
    volumes: ["${HEXA_CERTS}/uav2:/etc/hexa/certs:ro", "${HEXA_LOG_DIR:-./runs}:/log"]
    tmpfs: ["/tmp/iceoryx2:uid=10001,gid=10001,mode=0700"]
    shm_size: 268435456
    networks: [uav2]
    depends_on: [router, obstacle-gen, logger]

  # ---- uav3 ---------------------------------------------------------------------------------
  uav3:
    <<: *service
    init: true
    # The vehicle (its supervisor restarts its services): a new container would be a new
    # flight from the start, so it is never restarted.
    restart: "no"
    command: ["vehicle", "--scenario", *scenario, "--vehicle", "uav3",
              "--config", "/etc/hexa/services/default.toml",
              "--bridge-config", "/etc/hexa/bridge/fleet-vehicle.toml", "--log", "/log/uav3.mcap"]
    volumes: ["${HEXA_CERTS}/uav3:/etc/hexa/certs:ro", "${HEXA_LOG_DIR:-./runs}:/log"]
    tmpfs: ["/tmp/iceoryx2:uid=10001,gid=10001,mode=0700"]
    shm_size: 268435456
    networks: [uav3]
    depends_on: [router, obstacle-gen, logger]

networks:
  ground:
    internal: true
  uav0:
    internal: true
  uav1:
    internal: true
  uav2:
    internal: true
  uav3:
    internal: true
