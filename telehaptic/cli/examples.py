"""The examples each command's help ends with: real command lines (a test parses every
one), the two hosts' shown as `robot:` and `operator:`."""

EXAMPLES = {
    "sim": """examples:
  telehaptic sim --map map2 --algorithm vfh --delay-ms 200 --deadband relative:0.2
  telehaptic sim --profile thesis --delay-ms 200 --deadband relative:0.2   the thesis's protocol
  telehaptic sim --map map2 --rrd map2.rrd --json map2.json
  telehaptic sim --map map3 --web              watch it in a browser
  telehaptic sim --map map2 --operator keyboard --realtime   drive it yourself""",
    "run": """examples:
  telehaptic run --map map1 --delay-ms 200 --deadband relative:0.2
  telehaptic run --transport udp --delay-ms 1000 --jitter-ms 30 --loss 0.01
  telehaptic run --web --web-bind 0.0.0.0      watch from another machine""",
    "slave": """examples (docs/hosts.md, "Roles on two machines"):
  telehaptic pair lab1.pair                    once, then copy it to the robot (scp -p keeps its mode)
  robot:    telehaptic slave --listen tcp/0.0.0.0:7447 --pair lab1.pair --session lab1 --report slave.json
  operator: telehaptic master --connect tcp/ROBOT:7447 --pair lab1.pair --session lab1 --report master.json
  then:     telehaptic report slave.json master.json""",
    "netem": """examples:
  telehaptic netem --listen tcp/0.0.0.0:7448 --forward tcp/ROBOT:7447 --delay-ms 200 \\
                   --control unix:/tmp/netem.sock --report netem.json""",
    "experiment": """examples:
  telehaptic experiment config/experiments/thesis.toml --jobs 2 --out thesis-out
  telehaptic experiment config/experiments/smoke.toml --profile dense --out smoke-dense
  telehaptic experiment config/experiments/thesis.toml --cluster tls://lab-1:8786 --pair lab-cluster.pair""",
    "view": """examples:
  telehaptic view runs/latest                  the native viewer (needs a display)
  telehaptic view runs/latest --web --web-bind 0.0.0.0""",
}
EXAMPLES["master"] = EXAMPLES["slave"]
EXAMPLES["report"] = """examples:
  telehaptic report slave.json master.json netem.json --json summary.json
  telehaptic report runs/latest/slave.json runs/latest/master.json"""
EXAMPLES["config"] = """examples:
  telehaptic config                            the defaults, the best profile, and their hash
  telehaptic config --profile thesis           the thesis's protocol, as TOML that --config reads back"""
EXAMPLES["pair"] = """examples (docs/hosts.md, "Roles on two machines"):
  telehaptic pair lab1.pair                    then copy it:  scp -p lab1.pair ROBOT:
  robot:    telehaptic slave --listen udp/0.0.0.0:7447 --pair lab1.pair
  operator: telehaptic master --connect udp/ROBOT:7447 --pair lab1.pair"""
EXAMPLES["certs"] = """examples:
  telehaptic certs secure/ --host 10.0.0.2     then: --config secure/security.toml on both roles"""
