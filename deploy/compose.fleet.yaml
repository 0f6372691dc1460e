# A fleet of 4 vehicles,
#   uav0, uav1, uav2, uav3,
# each on a network of its own, joined to the others and to the ground only through our Zenoh
# router (QUIC, mutual TLS, an ACL by certificate identity: deploy/zenoh/router-fleet.json5 lets
# each vehicle publish only its own keys). A vehicle is a host: its services (plant,
# controller onboard, bridge, a logger of its own) share its memory (iceoryx2, the `<id>-shm`
# holder); its bridge sends its states, plans, telemetry and health out and brings the
# obstacles and the other vehicles' plans in. The ground runs one obstacle-gen and one logger
# for the fleet, as Zenoh clients of the router. The vehicle's own log (`<id>.mcap`) is
# complete when the link is not: what the ground's (`fleet.mcap`) misses while the router is
# down.
#
# Written by `hexa deploy fleet --vehicles 4`: edit that, not this file.
#
#   deploy/certs.sh deploy/certs ground uav0 uav1 uav2 uav3    # test certificates (never commit)
#   HEXA_CERTS=$PWD/deploy/certs HEXA_LOG_DIR=$PWD/runs/fleet \
#     docker-compose -f deploy/compose.fleet.yaml up
#   hexa export runs/fleet/fleet.mcap --csv runs/fleet/csv     # one folder per vehicle
#
# Each plant flies the scenario in real time and exits when it ends; `docker-compose down`
# stops the rest.

x-service: &service
  image: ${HEXA_IMAGE:-hexa:local}
  build: { context: .., dockerfile: deploy/Dockerfile }
  user: "10001:10001"
  # Restarted by Docker when the process dies of a fault; `docker kill`/`stop` leave it down.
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
  uav0-shm:
    <<: *service
    command: ["bus", "hold"]
    volumes: [uav0-iox:/tmp/iceoryx2]
    ipc: shareable
    shm_size: 268435456
    network_mode: none
  uav0-bridge:
    <<: *service
    command: ["bridge", "--node", "uav0-bridge", "--scenario", *scenario, "--vehicle", "uav0",
              "--config", "/etc/hexa/bridge/fleet-vehicle.toml"]
    volumes: [uav0-iox:/tmp/iceoryx2, "${HEXA_CERTS}/uav0:/etc/hexa/certs:ro"]
    ipc: "service:uav0-shm"
    networks: [uav0]
    depends_on: [uav0-shm, router]
  uav0-controller:
    <<: *service
    command: ["controller", "--scenario", *scenario, "--vehicle", "uav0",
              "--config", "/etc/hexa/services/default.toml"]
    volumes: [uav0-iox:/tmp/iceoryx2]
    ipc: "service:uav0-shm"
    network_mode: none
    depends_on: [uav0-shm]
  uav0-logger:
    <<: *service
    command: ["logger", "--out", "/log/uav0.mcap", "--scenario", *scenario, "--vehicle", "uav0",
              "--config", "/etc/hexa/services/default.toml"]
    volumes: [uav0-iox:/tmp/iceoryx2, "${HEXA_LOG_DIR:-./runs}:/log"]
    ipc: "service:uav0-shm"
    network_mode: none
    depends_on: [uav0-shm]
  uav0-plant:
    <<: *service
    command: ["plant-sim", "--scenario", *scenario, "--vehicle", "uav0",
              "--config", "/etc/hexa/services/default.toml"]
    volumes: [uav0-iox:/tmp/iceoryx2]
    ipc: "service:uav0-shm"
    network_mode: none
    depends_on: [uav0-shm, uav0-bridge, uav0-controller, uav0-logger, obstacle-gen, logger]

  # ---- uav1 ---------------------------------------------------------------------------------
  uav1-shm:
    <<: *service
    command: ["bus", "hold"]
    volumes: [uav1-iox:/tmp/iceoryx2]
    ipc: shareable
    shm_size: 268435456
    network_mode: none
  uav1-bridge:
    <<: *service
    command: ["bridge", "--node", "uav1-bridge", "--scenario", *scenario, "--vehicle", "uav1",
              "--config", "/etc/hexa/bridge/fleet-vehicle.toml"]
    volumes: [uav1-iox:/tmp/iceoryx2, "${HEXA_CERTS}/uav1:/etc/hexa/certs:ro"]
    ipc: "service:uav1-shm"
    networks: [uav1]
    depends_on: [uav1-shm, router]
  uav1-controller:
    <<: *service
    command: ["controller", "--scenario", *scenario, "--vehicle", "uav1",
              "--config", "/etc/hexa/services/default.toml"]
    volumes: [uav1-iox:/tmp/iceoryx2]
    ipc: "service:uav1-shm"
    network_mode: none
    depends_on: [uav1-shm]
  uav1-logger:
    <<: *service
    command: ["logger", "--out", "/log/uav1.mcap", "--scenario", *scenario, "--vehicle", "uav1",
              "--config", "/etc/hexa/services/default.toml"]
    volumes: [uav1-iox:/tmp/iceoryx2, "${HEXA_LOG_DIR:-./runs}:/log"]
    ipc: "service:uav1-shm"
    network_mode: none
    depends_on: [uav1-shm]
  uav1-plant:
    <<: *service
    command: ["plant-sim", "--scenario", *scenario, "--vehicle", "uav1",
              "--config", "/etc/hexa/services/default.toml"]
    volumes: [uav1-iox:/tmp/iceoryx2]
    ipc: "service:uav1-shm"
    network_mode: none
    depends_on: [uav1-shm, uav1-bridge, uav1-controller, uav1-logger, obstacle-gen, logger]

  # ---- uav2 ---------------------------------------------------------------------------------
  uav2-shm:
    <<: *service
    command: ["bus", "hold"]
    volumes: [uav2-iox:/tmp/iceoryx2]
    ipc: shareable
    shm_size: 268435456
    network_mode: none
  uav2-bridge:
    <<: *service
    command: ["bridge", "--node", "uav2-bridge", "--scenario", *scenario, "--vehicle", "uav2",
              "--config", "/etc/hexa/bridge/fleet-vehicle.toml"]
    volumes: [uav2-iox:/tmp/iceoryx2, "${HEXA_CERTS}/uav2:/etc/hexa/certs:ro"]
    ipc: "service:uav2-shm"
    networks: [uav2]
    depends_on: [uav2-shm, router]
  uav2-controller:
    <<: *service
    command: ["controller", "--scenario", *scenario, "--vehicle", "uav2",
              "--config", "/etc/hexa/services/default.toml"]
    volumes: [uav2-iox:/tmp/iceoryx2]
    ipc: "service:uav2-shm"
    network_mode: none
    depends_on: [uav2-shm]
  uav2-logger:
    <<: *service
    command: ["logger", "--out", "/log/uav2.mcap", "--scenario", *scenario, "--vehicle", "uav2",
              "--config", "/etc/hexa/services/default.toml"]
    volumes: [uav2-iox:/tmp/iceoryx2, "${HEXA_LOG_DIR:-./runs}:/log"]
    ipc: "service:uav2-shm"
    network_mode: none
    depends_on: [uav2-shm]
  uav2-plant:
    <<: *service
    command: ["plant-sim", "--scenario", *scenario, "--vehicle", "uav2",
              "--config", "/etc/hexa/services/default.toml"]
    volumes: [uav2-iox:/tmp/iceoryx2]
    ipc: "service:uav2-shm"
    network_mode: none
    depends_on: [uav2-shm, uav2-bridge, uav2-controller, uav2-logger, obstacle-gen, logger]

  # ---- uav3 ---------------------------------------------------------------------------------
  uav3-shm:
    <<: *service
    command: ["bus", "hold"]
    volumes: [uav3-iox:/tmp/iceoryx2]
    ipc: shareable
    shm_size: 268435456
    network_mode: none
  uav3-bridge:
    <<: *service
    command: ["bridge", "--node", "uav3-bridge", "--scenario", *scenario, "--vehicle", "uav3",
              "--config", "/etc/hexa/bridge/fleet-vehicle.toml"]
    volumes: [uav3-iox:/tmp/iceoryx2, "${HEXA_CERTS}/uav3:/etc/hexa/certs:ro"]
    ipc: "service:uav3-shm"
    networks: [uav3]
    depends_on: [uav3-shm, router]
  uav3-controller:
    <<: *service
    command: ["controller", "--scenario", *scenario, "--vehicle", "uav3",
              "--config", "/etc/hexa/services/default.toml"]
    volumes: [uav3-iox:/tmp/iceoryx2]
    ipc: "service:uav3-shm"
    network_mode: none
    depends_on: [uav3-shm]
  uav3-logger:
    <<: *service
    command: ["logger", "--out", "/log/uav3.mcap", "--scenario", *scenario, "--vehicle", "uav3",
              "--config", "/etc/hexa/services/default.toml"]
    volumes: [uav3-iox:/tmp/iceoryx2, "${HEXA_LOG_DIR:-./runs}:/log"]
    ipc: "service:uav3-shm"
    network_mode: none
    depends_on: [uav3-shm]
  uav3-plant:
    <<: *service
    command: ["plant-sim", "--scenario", *scenario, "--vehicle", "uav3",
              "--config", "/etc/hexa/services/default.toml"]
    volumes: [uav3-iox:/tmp/iceoryx2]
    ipc: "service:uav3-shm"
    network_mode: none
    depends_on: [uav3-shm, uav3-bridge, uav3-controller, uav3-logger, obstacle-gen, logger]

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

volumes:
  uav0-iox: {}
  uav1-iox: {}
  uav2-iox: {}
  uav3-iox: {}
