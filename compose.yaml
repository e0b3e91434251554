# slave <- netem <- master, each in its own container on one bridge network.
#   docker compose up --abort-on-container-exit
# The master reaches the slave only through the relay (200 ms each way here);
# reports land in ./runs/compose/ on the host.
name: telehaptic

services:
  slave:
    build: .
    image: telehaptic:latest
    command: ["slave", "--map", "map1", "--algorithm", "prf", "--delay-ms", "200",
              "--deadband", "relative:0.2", "--session", "compose",
              "--listen", "tcp/0.0.0.0:7447", "--report", "/runs/slave.json"]
    volumes: ["./runs/compose:/runs"]
    networks: [teleop]

  netem:
    image: telehaptic:latest
    depends_on: [slave]
    command: ["netem", "--listen", "tcp/0.0.0.0:7448", "--forward", "tcp/slave:7447",
              "--delay-ms", "200", "--control", "0.0.0.0:7449", "--control-secret-file", "/runs/control.secret",
              "--report", "/runs/netem.json"]
    volumes: ["./runs/compose:/runs"]
    networks: [teleop]

  master:
    image: telehaptic:latest
    depends_on: [netem]
    command: ["master", "--map", "map1", "--algorithm", "prf", "--delay-ms", "200",
              "--deadband", "relative:0.2", "--session", "compose",
              "--connect", "tcp/netem:7448", "--report", "/runs/master.json"]
    volumes: ["./runs/compose:/runs"]
    networks: [teleop]

networks:
  teleop: {}
