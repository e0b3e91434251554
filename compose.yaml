# slave <- netem <- master, each in its own container on one bridge network.
#   mkdir -p runs/compose && docker compose run --rm --no-deps pair && docker compose up
#                                                     (podman-compose: the same)
# The first step pairs the roles once: runs/compose/session.pair (mode 0600) holds the
# session's credentials, and both roles speak mutual TLS with it (docs/security.md); the
# relay carries the encrypted bytes. Without it the roles refuse to start.
# The master reaches the slave only through the relay (200 ms each way here). The session
# ends by itself: the slave at the goal (or collision, time limit), the master when the
# slave says so, the relay 5 s after the last byte it carried; then `compose up` returns.
# The three reports land in ./runs/compose/ on the host, owned by whoever owns that folder
# (the roles run as its owner: telehaptic/run/container.py). The outcome: each container's exit
# status (`docker compose ps -a`), the roles' last lines, and
#   telehaptic report runs/compose/slave.json runs/compose/master.json runs/compose/netem.json
# The relay's control port is published on the host's loopback (127.0.0.1:7449); its secret
# is runs/compose/control.secret (docs/containers.md).
name: telehaptic

x-role: &role
  image: telehaptic:roles
  volumes: ["./runs/compose:/runs"]
  networks: [teleop]

services:
  pair:
    <<: *role
    command: ["pair", "/runs/session.pair", "--if-missing"]

  slave:
    <<: *role
    build: {context: ., target: roles}
    command: ["slave", "--map", "map1", "--algorithm", "prf", "--delay-ms", "200",
              "--deadband", "relative:0.2", "--session", "compose",
              "--listen", "tcp/0.0.0.0:7447", "--pair", "/runs/session.pair", "--report", "/runs/slave.json"]
    healthcheck:
      test: ["CMD", "python", "-m", "telehaptic.run.healthcheck", "tcp", "7447"]
      interval: 2s
      timeout: 2s
      retries: 15

  netem:
    <<: *role
    depends_on: {slave: {condition: service_healthy}}
    command: ["netem", "--listen", "tcp/0.0.0.0:7448", "--forward", "tcp/slave:7447",
              "--delay-ms", "200", "--control", "0.0.0.0:7449", "--control-secret-file", "/runs/control.secret",
              "--end-when-idle", "5", "--report", "/runs/netem.json"]
    ports: ["127.0.0.1:7449:7449"]
    healthcheck:
      test: ["CMD", "python", "-m", "telehaptic.run.healthcheck", "tcp", "7448"]
      interval: 2s
      timeout: 2s
      retries: 15

  master:
    <<: *role
    depends_on: {netem: {condition: service_healthy}}
    command: ["master", "--map", "map1", "--algorithm", "prf", "--delay-ms", "200",
              "--deadband", "relative:0.2", "--session", "compose",
              "--connect", "tcp/netem:7448", "--pair", "/runs/session.pair", "--report", "/runs/master.json"]

networks:
  teleop: {}
