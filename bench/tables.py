"""The figures of README.md, BENCHMARKS.md and docs/ (bench/regen.py writes them), each a
function of the number of worker processes that returns its block's Markdown body.

Quick figures run simulated sessions only (virtual time, deterministic for their seeds);
long ones run `telehaptic run` on loopback, whole experiments, or time things."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from bench.grid import CACHE, PAIRS, ROOT, Figure, distributed, keep, kept, median, sims, table, task
from telehaptic.session import SessionOptions

DELAY_MS = 200.0  # the thesis's one-way delay (section 4-2-1)
BAND = "relative:0.2"


def _ok(s: dict[str, Any]) -> bool:
    return s["energy"]["forward_min_j"] >= 0.0 and s["energy"]["backward_min_j"] >= 0.0


def smoke(jobs: int) -> str:
    """One run of each map and algorithm at 200 ms with the relative deadband: what a user's
    first `sim` gives. tests/bench/test_regen.py makes it again and compares."""
    runs = sims(
        [
            task(SessionOptions(map=m, algorithm=a, delay_ms=DELAY_MS, deadband=BAND, time_limit_s=120.0))
            for m, a in PAIRS
        ],
        jobs,
    )
    rows = [
        (
            s["map"],
            s["algorithm"],
            "goal" if s["reached_goal"] else "COLLIDED" if s["collided"] else "timed out",
            f"{s['time_s']:.2f}",
            f"{s['felt_force']['rmse_n']:.3f}",
            f"{s['streams']['m2s_wave']['reduction_pct']:.1f} / {s['streams']['s2m_wave']['reduction_pct']:.1f}",
            f"{s['frames']['m2s']['frames_per_s']:.2f} / {s['frames']['s2m']['frames_per_s']:.2f}",
            "yes" if _ok(s) else "NO",
        )
        for s in runs
    ]
    head = (
        "map",
        "algorithm",
        "outcome",
        "time s",
        "felt RMSE N",
        "wave reduction % m2s / s2m",
        "frames/s m2s / s2m",
        "passive",
    )
    return f"`telehaptic sim --map MAP --algorithm ALG --delay-ms 200 --deadband {BAND}`, seed 0:\n\n" + table(
        head, rows
    )


def compression(jobs: int) -> str:
    """What compression costs in time: relative 0.2 against no deadband, 200 ms, seeds 0-4."""
    seeds = range(5)
    cases = [(m, a, band, seed) for m, a in PAIRS for band in ("none", BAND) for seed in seeds]
    runs = sims(
        [task(SessionOptions(map=m, algorithm=a, seed=seed, delay_ms=DELAY_MS, deadband=b)) for m, a, b, seed in cases],
        jobs,
    )
    by: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for (m, a, b, _), s in zip(cases, runs, strict=True):
        by.setdefault((m, a, b), []).append(s)
    rows, kept_rows = [], []
    for m, a in PAIRS:
        plain, coded = by[(m, a, "none")], by[(m, a, BAND)]
        t_plain, t_coded = median(s["time_s"] for s in plain), median(s["time_s"] for s in coded)
        goals = sum(s["reached_goal"] for s in plain + coded)
        ratio = t_coded / t_plain
        red = median(s["streams"]["s2m_wave"]["reduction_pct"] for s in coded)
        rows.append((m, a, f"{t_plain:.2f}", f"{t_coded:.2f}", f"×{ratio:.2f}", f"{red:.1f}", f"{goals}/10"))
        kept_rows.append({"map": m, "algorithm": a, "none_s": t_plain, "coded_s": t_coded, "ratio": ratio})
    keep("compression", kept_rows)
    head = ("map", "algorithm", "time s, none", f"time s, {BAND}", "slower by", "s2m wave reduction %", "goals")
    return (
        f"Median time to goal over seeds 0-4, `telehaptic sim --delay-ms 200` with `--deadband none` and "
        f"`--deadband {BAND}`:\n\n" + table(head, rows)
    )


def noise(jobs: int) -> str:
    """Sonar noise of sigma 0.5 m (the thesis's worst, Tables 5-13 ... 5-16), with and without
    compression: 3 maps x 2 algorithms x 10 seeds each."""
    cases = [(m, a, b, seed) for b in ("none", BAND) for m, a in PAIRS for seed in range(10)]
    runs = sims(
        [
            task(SessionOptions(map=m, algorithm=a, seed=seed, delay_ms=DELAY_MS, deadband=b, noise_m=0.5))
            for m, a, b, seed in cases
        ],
        jobs,
    )
    rows, totals = [], {}
    for band in ("none", BAND):
        for m, a in PAIRS:
            cell = [s for (mm, aa, b, _), s in zip(cases, runs, strict=True) if (mm, aa, b) == (m, a, band)]
            goals = sum(s["reached_goal"] for s in cell)
            times = [s["time_s"] for s in cell if s["reached_goal"]]
            rows.append(
                (
                    band,
                    m,
                    a,
                    f"{goals}/10",
                    sum(s["collided"] for s in cell),
                    sum(s["timed_out"] for s in cell),
                    f"{median(times):.1f}" if times else "—",
                )
            )
        every = [s for (_, _, b, _), s in zip(cases, runs, strict=True) if b == band]
        totals[band] = {"goals": sum(s["reached_goal"] for s in every), "collided": sum(s["collided"] for s in every)}
        rows.append((f"**{band}, all**", "", "", f"**{totals[band]['goals']}/60**", totals[band]["collided"], "", ""))
    keep("noise", totals)
    head = ("deadband", "map", "algorithm", "goals", "collisions", "timed out", "median time s (goals)")
    return "`telehaptic sim --delay-ms 200 --noise 0.5`, seeds 0-9, time limit 120 s:\n\n" + table(head, rows)


def profiles(jobs: int) -> str:
    """The named profiles side by side at 200 ms with the relative deadband, seed 0."""
    names = ("default", "dense", "thesis")
    cases = [(p, m, a, b) for p in names for m, a in PAIRS for b in ("none", BAND)]
    runs = sims(
        [task(SessionOptions(map=m, algorithm=a, delay_ms=DELAY_MS, deadband=b, profile=p)) for p, m, a, b in cases],
        jobs,
    )
    got = dict(zip(cases, runs, strict=True))
    rows = []
    for p in names:
        cell = [got[(p, m, a, BAND)] for m, a in PAIRS]
        ratios = [got[(p, m, a, BAND)]["time_s"] / got[(p, m, a, "none")]["time_s"] for m, a in PAIRS]
        rows.append(
            (
                f"`{p}`",
                f"{sum(s['reached_goal'] for s in cell)}/6",
                sum(s["collided"] for s in cell),
                f"×{min(ratios):.2f}–{max(ratios):.2f}",
                f"{median(s['felt_force']['rmse_n'] for s in cell):.3f}",
                f"{median(s['feedback']['reduction_pct'] for s in cell):.1f}",
                f"{median(s['frames']['m2s']['frames_per_s'] for s in cell):.1f} / "
                f"{median(s['frames']['s2m']['frames_per_s'] for s in cell):.1f}",
                "yes" if all(_ok(s) for s in cell) else "NO",
            )
        )
    head = (
        "profile",
        "goals",
        "collisions",
        f"time {BAND} / none",
        "felt RMSE N (median)",
        "feedback reduction % (median)",
        "frames/s m2s / s2m (median)",
        "passive",
    )
    return (
        f"Maps 1-3 × PRF/VFH+, `telehaptic sim --delay-ms 200 --deadband {BAND} --profile NAME`, seed 0 "
        "(the time against the same profile without a deadband):\n\n" + table(head, rows)
    )


def profile_keys(jobs: int) -> str:
    """Each named profile's keys where it differs from the defaults (config/profiles/*.toml)."""
    from telehaptic.common.config_dict import config_to_dict
    from telehaptic.configfile import _toml_value, load_config, profile_names, read_profile

    def flat(name: str) -> dict[str, Any]:
        body = config_to_dict(load_config(profile=name))
        return {f"{sec}.{key}": v for sec, keys in body.items() for key, v in keys.items()}

    base = flat("default")
    others = [n for n in profile_names() if n != "default"]
    got = {n: flat(n) for n in others}
    keys = sorted({k for n in others for k in base if got[n][k] != base[k]})

    def shown(value: Any) -> str:
        return f"`{_toml_value(value)}`"

    rows = [
        (f"`{k}`", shown(base[k]), *(shown(got[n][k]) if got[n][k] != base[k] else "" for n in others)) for k in keys
    ]
    about = "".join(f"- `{n}`: {read_profile(n)[0]}\n" for n in others)
    return about + "\n" + table(("key", "default", *others), rows)


def frame_sizes(jobs: int) -> str:
    """The bytes of a frame by what it carries (common/wire.py), 30 s into a session at 20 Hz
    (tick 600; time_ns takes 9 bytes from 4.3 s on, in `sim` as under `run`), and the echo a
    distributed frame carries about once a second."""
    from telehaptic.common.wire import M2S, S2M, CmdMsg, Echo, Frame, GuideMsg, WaveMsg, encode_frame

    epoch, tick, t_ns = 3_000_000_000, 600, 1_766_400_000 * 10**9
    wave = WaveMsg(epoch, tick, tick, t_ns, (0.625,), 1.5)
    cmd = CmdMsg(epoch, tick, tick, t_ns, 0.0, heading_offset_rad=0.125)
    guide = GuideMsg(epoch, tick, tick, t_ns, 0.5, 1, 0.5, 4.25, 3.5, 0.75, 0.25)
    kinds = {
        "m2s: wave + command": (M2S, (wave, cmd)),
        "m2s: command alone (a heartbeat)": (M2S, (cmd,)),
        "m2s: wave alone": (M2S, (wave,)),
        "s2m: wave + guidance": (S2M, (wave, guide)),
        "s2m: guidance alone (a heartbeat)": (S2M, (guide,)),
        "s2m: wave alone": (S2M, (wave,)),
    }
    rows = [(k, len(encode_frame(Frame(d, epoch, tick, tick, t_ns, parts)))) for k, (d, parts) in kinds.items()]
    echo = Echo(t_ns, 2_000_000, epoch)
    extra = len(encode_frame(Frame(M2S, epoch, tick, tick, t_ns, (), echo))) - len(
        encode_frame(Frame(M2S, epoch, tick, tick, t_ns, ()))
    )
    return (
        "30 s into a session at 20 Hz (tick 600):\n\n"
        + table(("a frame carrying", "bytes"), rows)
        + f"\nAn echo (distributed sessions) adds {extra} bytes to the frame it rides on. With `operator.heading` "
        '"measured" or "predicted" the command is ω (one value, no list); with "predicted" the '
        "guidance carries a command tick more.\n"
    )


def let_go(jobs: int) -> str:
    """A person's let-go at full speed on map 1 (a replayed hand, virtual time): how soon the
    robot is below 0.01 m/s, against the bound tests/integration/test_let_go.py asserts."""
    from telehaptic.configfile import load_config
    from telehaptic.drivers.sim import Trace, run_sim
    from telehaptic.maps_io import load_map
    from telehaptic.master.keys import InputTrack

    cfg = load_config()
    spec = load_map("map1", cfg.robot.body_radius_m)
    rows = []
    for delay_ms in (0.0, 200.0, 500.0, 1000.0):
        trace = Trace()
        opts = SessionOptions(map="map1", operator="replay", delay_ms=delay_ms, time_limit_s=20.0)
        run_sim(opts, cfg, spec, trace, replay=InputTrack(((0, 1.0, 0.0), (200, 0.0, 0.0))))
        stopped = next(k for k in range(200, len(trace.v_mps)) if all(abs(v) < 0.01 for v in trace.v_mps[k:]))
        bound = delay_ms / 1000.0 + cfg.transport.watchdog_ramp_s + 2 / cfg.session.rate_hz
        rows.append((f"{delay_ms:g} ms", f"{(stopped - 200) / cfg.session.rate_hz:.2f} s", f"{bound:.2f} s"))
    return (
        "`telehaptic sim --map map1 --operator replay --delay-ms D`, the hand at full push for 10 s, then off:\n\n"
        + table(("one-way delay", "let-go to below 0.01 m/s", "bound: the delay, the ramp, a tick each way"), rows)
    )


def speed(jobs: int) -> str:
    from bench.realtime_factor import before_table, grid_table, realtime_table

    return realtime_table(repeat=3) + before_table(repeat=3) + grid_table()


def sweeps(jobs: int) -> str:
    from bench.sweeps import sweeps_table

    return sweeps_table()


def startup(jobs: int) -> str:
    from bench.startup import startup_table

    return startup_table(repeat=7)


def stop_bounds(jobs: int) -> str:
    from bench.stop_bounds import stop_table

    return stop_table()


def sim_vs_run(jobs: int) -> str:
    """The same options in both drivers: `sim` predicts `run` (maps 1-3 x PRF/VFH+, seeds 0-4,
    200 ms, relative 0.2; run over TCP on loopback, one session at a time)."""
    rows, data = [], []
    for m, a in PAIRS:
        sim_t, run_t = [], []
        for seed in range(5):
            args = ["--map", m, "--algorithm", a, "--seed", str(seed), "--delay-ms", "200", "--deadband", BAND]
            sim_s = sims([task(SessionOptions(map=m, algorithm=a, seed=seed, delay_ms=DELAY_MS, deadband=BAND))], 1)
            run_s = distributed(args)
            sim_t.append(sim_s[0]["time_s"])
            run_t.append(run_s["time_s"])
        ratio = median(run_t) / median(sim_t)
        data.append({"map": m, "algorithm": a, "sim_s": median(sim_t), "run_s": median(run_t), "ratio": ratio})
        rows.append((m, a, f"{median(sim_t):.2f}", f"{median(run_t):.2f}", f"{100 * (ratio - 1):+.1f} %"))
    keep("sim-vs-run", data)
    head = ("map", "algorithm", "sim: median time s", "run: median time s", "run against sim")
    return (
        f"Seeds 0-4, `--delay-ms 200 --deadband {BAND}`: `telehaptic sim` on virtual time, `telehaptic run` "
        "(TCP, loopback, the wall clock):\n\n" + table(head, rows)
    )


def wire(jobs: int) -> str:
    from bench.wire_capture import wire_table

    return wire_table()


def loop(jobs: int) -> str:
    from bench.distributed import loop_table

    return loop_table()


def headline(jobs: int) -> str:
    """README's figures, from the raw results the other figures kept (made after them)."""
    comp, nz, w = kept("compression"), kept("noise"), kept("wire")
    worst = max(comp, key=lambda r: r["ratio"])
    coded = nz[BAND]
    rows = [
        (
            "compression slows the robot by at most",
            f"×{worst['ratio']:.2f} ({worst['map']} {worst['algorithm']}; seeds 0-4, 200 ms, {BAND})",
        ),
        ("goals at σ = 0.5 m sonar noise", f"{nz['none']['goals']}/60 without a deadband, {coded['goals']}/60 with"),
        ("collisions at σ = 0.5 m", f"{nz['none']['collided'] + coded['collided']} of 120"),
    ]
    for r in w:
        if r["deadband"] == BAND:
            rows.append(
                (
                    f"packets/s each way over {r['transport'].upper()} ({r.get('spoken', r['transport']).upper()}), "
                    f"{r['map']} {r['algorithm']}",
                    f"{r['m2s_pps']:.1f} / {r['s2m_pps']:.1f} (×{r['m2s_floor_x']:.2f} / ×{r['s2m_floor_x']:.2f} "
                    f"the heartbeat's floor; {r['none_pps']:.1f} without a deadband)",
                )
            )
    return table(("the default profile", "measured"), rows)


def latency(jobs: int) -> str:
    from bench.distributed import latency_table

    return latency_table()


def soak(jobs: int) -> str:
    from bench.soak import soak_table

    return soak_table()


def tls(jobs: int) -> str:
    """What the default security costs on the wire (docs/security.md): the same session
    insecure and paired (mutual TLS over TCP, QUIC over UDP), map 2, VFH+, 200 ms, relative
    0.2; the master's leg as the relay counts it (TCP segments with their ACKs, datagrams)."""
    rows = []
    for transport in ("tcp", "udp"):
        base = ["--map", "map2", "--algorithm", "vfh", "--delay-ms", "200", "--deadband", BAND]
        base += ["--transport", transport]
        for security in ("insecure", "paired"):
            s = distributed([*base, "--insecure"] if security == "insecure" else base)
            w, f = s["wire"], s["frames"]
            per_packet = [w[f"{d}_leg_l2_bytes"] / max(1, w[f"{d}_leg_packets"]) for d in ("m2s", "s2m")]
            rows.append(
                (
                    transport,
                    s["security"],
                    s["link_protocol"],
                    "goal" if s["reached_goal"] else s["end_reason"],
                    f"{f['m2s']['frames_per_s']:.1f} / {f['s2m']['frames_per_s']:.1f}",
                    f"{w['m2s_leg_packets_per_s']:.1f} / {w['s2m_leg_packets_per_s']:.1f}",
                    f"{w['m2s_leg_l2_bytes_per_s']:,.0f} / {w['s2m_leg_l2_bytes_per_s']:,.0f}",
                    f"{per_packet[0]:.0f} / {per_packet[1]:.0f}",
                )
            )
    head = (
        "transport",
        "security",
        "spoken",
        "outcome",
        "frames/s m2s / s2m",
        "packets/s m2s / s2m",
        "L2 B/s m2s / s2m",
        "L2 B per packet m2s / s2m",
    )
    cmd = f"`telehaptic run --map map2 --algorithm vfh --delay-ms 200 --deadband {BAND} --transport T [--insecure]`"
    return cmd + ", the master's leg:\n\n" + table(head, rows)


def udp_start(jobs: int) -> str:
    from bench.udp_start import udp_table

    return udp_table()


# --- the thesis's experiments (docs/reproduction.md) -------------------------------------------


def _experiment(name: str, jobs: int, figures: bool = False) -> tuple[Path, str]:
    """`telehaptic experiment config/experiments/NAME.toml` into build/figures/experiment-NAME
    (made anew); its folder and its tables.md below the title line."""
    out = CACHE / f"experiment-{name}"
    shutil.rmtree(out, ignore_errors=True)
    cmd = [sys.executable, "-m", "telehaptic", "experiment", str(ROOT / "config" / "experiments" / f"{name}.toml")]
    cmd += ["--jobs", str(jobs), "--out", str(out), *([] if figures else ["--no-figures"])]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"regen: {' '.join(cmd)}: exit {done.returncode}: {done.stderr.strip()[-400:]}")
    text = (out / "tables.md").read_text()
    return out, text.split("\n", 1)[1].lstrip("\n")


def _section(tables_md: str, heading: str) -> str:
    """One `## heading` section of a tables.md, without its heading."""
    return tables_md.split(f"## {heading}\n", 1)[1].split("\n## ", 1)[0].strip() + "\n"


def _results(out: Path) -> list[dict[str, Any]]:
    return [
        {**r["summary"], "set": r["set"]} for r in map(json.loads, (out / "results.jsonl").open()) if "summary" in r
    ]


def thesis(jobs: int) -> dict[str, str]:
    """The thesis's grid on its protocol, with its figures (docs/figures/: Fig. 5-1, 5-2 ...)."""
    out, text = _experiment("thesis", jobs, figures=True)
    for png in ("force_prf_vs_vfh.png", "deadband_sent_vs_felt.png", "trajectories.png", "noise.png"):
        shutil.copyfile(out / "figures" / png, ROOT / "docs" / "figures" / png)
    return {"thesis": text, "thesis.summary": _section(text, "Summary")}


def ours(jobs: int) -> dict[str, str]:
    """The thesis's grid on the default profile, and what it meets."""
    out, text = _experiment("ours", jobs)
    runs = _results(out)

    def cells(set_name: str) -> dict[tuple[str, str, str], list[dict[str, Any]]]:
        by: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
        for s in runs:
            if s["set"] == set_name:
                by.setdefault((s["map"], s["algorithm"], s["deadband"]), []).append(s)
        return by

    set2, set3 = cells("set2"), cells("set3")
    ratios = [
        median(r["time_s"] for r in runs3) / median(r["time_s"] for r in set2[(m, a, "none")])
        for (m, a, _), runs3 in set3.items()
    ]
    cut = {
        a: [median(r["feedback"]["reduction_pct"] for r in v) for (_, aa, _), v in set3.items() if aa == a]
        for a in ("prf", "vfh")
    }
    noisy = [s for s in runs if s["set"] == "set4"]
    worst = [s for s in noisy if s["noise_m"] == 0.5]
    rows = [
        (
            "feedback reduction, set 3 (median of each cell)",
            f"PRF {min(cut['prf']):.1f}–{max(cut['prf']):.1f} %, VFH+ {min(cut['vfh']):.1f}–{max(cut['vfh']):.1f} %",
        ),
        ("time with compression against set 2's", f"{100 * (min(ratios) - 1):+.1f} … {100 * (max(ratios) - 1):+.1f} %"),
        ("collisions under sonar noise (set 4)", f"{sum(s['collided'] for s in noisy)} of {len(noisy)}"),
        ("goals at σ = 0.5 m", f"{sum(s['reached_goal'] for s in worst)} of {len(worst)}"),
        (
            "runs with both channels passive",
            f"{sum(_ok(s) for s in runs)} of {len(runs)}",
        ),
    ]
    return {"ours": text, "ours.targets": table(("measure", "the default profile"), rows)}


def ablation(jobs: int) -> dict[str, str]:
    _, text = _experiment("ablation", jobs)
    return {"ablation": text, "ablation.by-set": _section(text, "By set")}


def corridor(jobs: int) -> dict[str, str]:
    """Map 1's width against the PRF-VFH+ comparison, on the thesis's protocol without noise."""
    out, text = _experiment("corridor", jobs)
    runs = [s for s in _results(out) if s["set"] == "thesis" and s["noise_m"] == 0.0]
    widths = sorted({s["map"] for s in runs}, key=lambda m: float(m.rsplit("_w", 1)[1]))

    def cell(m: str, a: str, key: str) -> str:
        got = [s for s in runs if s["map"] == m and s["algorithm"] == a]
        value = median(s["feedback"]["reduction_pct"] if key == "cut" else s["time_s"] for s in got)
        return f"{value:.1f}" if key == "cut" else f"{value:.2f}"

    head = ("corridor width m", *(m.rsplit("_w", 1)[1] for m in widths))
    rows = [
        ("PRF reduction %", *(cell(m, "prf", "cut") for m in widths)),
        ("VFH+ reduction %", *(cell(m, "vfh", "cut") for m in widths)),
        ("VFH+ time s", *(cell(m, "vfh", "time") for m in widths)),
    ]
    return {"corridor": text, "corridor.sweep": table(head, rows)}


def noise_fine(jobs: int) -> str:
    """Sonar noise in fine steps, 10,080 runs (config/experiments/noise_fine.toml)."""
    from bench.noise_sweep import noise_fine_figure

    out, _ = _experiment("noise_fine", jobs)
    return noise_fine_figure(out)


def delay(jobs: int) -> str:
    """Who closes the heading loop, against the one-way delay (config/experiments/delay.toml)."""
    from bench.delay_table import delay_table

    out, _ = _experiment("delay", jobs)
    return (
        "`telehaptic experiment config/experiments/delay.toml`: maps 1-3 × PRF/VFH+ × 5 seeds a cell; the time "
        "is the mean of the runs, against the same cell at 0 ms (the worst map and algorithm beside it):\n\n"
        + delay_table(str(out / "results.csv"))
    )


# --- the project itself -------------------------------------------------------------------------


def tests(jobs: int) -> str:
    """How many tests `make test` runs, folder by folder."""
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    ids = [line for line in done.stdout.splitlines() if "::" in line]
    by: dict[str, int] = {}
    for i in ids:
        by[i.split("/")[1]] = by.get(i.split("/")[1], 0) + 1
    rows = [(f"`tests/{k}/`", n) for k, n in sorted(by.items())] + [("**all**", f"**{len(ids)}**")]
    return "`python -m pytest --collect-only -q`:\n\n" + table(("folder", "tests"), rows)


def suite(jobs: int) -> str:
    """`make test` on a fresh clone of this commit: the install, the linters and the suite."""
    import tempfile

    from bench.regen import commit, write_figure

    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run(["git", "clone", "-q", str(ROOT), f"{tmp}/p"], check=True)
        # the clone's own block of this figure holds a placeholder: its tests check every block
        me = next(f for f in FIGURES if f.name == "suite")
        write_figure(me, "(being measured)\n", [Path(tmp) / "p" / "BENCHMARKS.md"], commit())
        t0 = time.monotonic()
        done = subprocess.run(["make", "test"], cwd=f"{tmp}/p", capture_output=True, text=True)
        wall = time.monotonic() - t0
    last = [line for line in done.stdout.splitlines() if " passed" in line or " failed" in line][-1:]
    rows = [
        ("`make test` on a fresh clone (install, ruff, mypy, pytest)", f"{wall / 60:.1f} min, exit {done.returncode}")
    ]
    rows += [("pytest's last line", last[0].strip("= ") if last else "—")]
    rows += [("failed", line.split(" ")[1]) for line in done.stdout.splitlines() if line.startswith("FAILED ")]
    return table(("`make test`", "measured"), rows)


FIGURES = (
    Figure("smoke", False, ("default",), smoke),
    Figure("compression", False, ("default",), compression),
    Figure("noise", False, ("default",), noise),
    Figure("profiles", False, ("default", "dense", "thesis"), profiles),
    Figure("profile-keys", False, ("default", "dense", "thesis"), profile_keys),
    Figure("frame-sizes", False, (), frame_sizes),
    Figure("let-go", False, ("default",), let_go),
    Figure("stop-bounds", False, ("default", "dense"), stop_bounds),
    Figure("speed", False, ("default",), speed),
    Figure("startup", False, ("default",), startup),
    Figure("sweeps", True, ("thesis",), sweeps),
    Figure("wire", True, ("default",), wire),
    Figure("sim-vs-run", True, ("default",), sim_vs_run),
    Figure("loop", True, ("default",), loop),
    Figure("headline", True, ("default",), headline),
    Figure("latency", True, (), latency),
    Figure("udp-start", True, ("default",), udp_start),
    Figure("soak", True, ("default",), soak),
    Figure("tls", True, ("default",), tls),
    Figure("thesis", True, ("thesis",), thesis),
    Figure("ours", True, ("default",), ours),
    Figure("ablation", True, ("thesis", "default", "dense"), ablation),
    Figure("corridor", True, ("thesis", "default"), corridor),
    Figure("delay", True, ("default",), delay),
    Figure("noise-fine", True, ("default",), noise_fine),
    Figure("tests", False, (), tests),
    Figure("suite", True, (), suite),
)
