"""The controller in real time on loopback: ``tdbs serve-plant`` and ``tdbs hil`` of Simulation
1 (configs/elbow.yaml, 10 s at 1 kHz) as two processes, as a user runs them.

Each scenario reports the periods on time (target: at least 99.9 % on an idle machine with
the compiled backend), the misses and overruns, the round trip and jitter percentiles, the
drift of the periods against the wall clock (target: 10 s of periods in 10 s to within a
period), the tracking error beside the offline run's (target: within 10 %), and the load
it ran under, measured (the load average and how busy the cores were during the run, from
/proc/stat). ``load`` adds a process burning each core for the run.

    nice -n -5 python benchmarks/bench_realtime.py [--scenarios idle load] [--priority 20]
        [--watchdog S --timeout PERIODS] [--quick] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import machine, print_machine, write_results  # noqa: E402


def _burn() -> None:
    signal.signal(signal.SIGTERM, lambda *_: os._exit(0))
    while True:
        pass


def _cpu_times() -> tuple[float, float]:
    """(busy, total) jiffies of all cores, from /proc/stat (None on other systems)."""
    try:
        fields = [float(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    except OSError:
        return None
    idle = fields[3] + fields[4]
    return sum(fields) - idle, sum(fields)


def _tdbs(*args) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "tdbs", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def scenario(name: str, args, folder: Path) -> dict:
    sets = [f"simulation.duration={args.duration}", f"controller.period={args.period}"]
    sets = [x for s in sets for x in ("--set", s)]
    common = [] if args.priority is None else ["--priority", str(args.priority)]
    log = folder / f"{name}-plant"
    plant = _tdbs("serve-plant", "elbow", "--port", "0", "--sessions", "1", "--log",
                  str(log), *sets, *common,
                  *([] if args.watchdog is None else ["--watchdog", str(args.watchdog)]))
    address = None
    for line in plant.stderr:
        if "listening: address " in line:
            address = line.split("listening: address ", 1)[1].split(",", 1)[0]
            break
    if address is None:
        raise SystemExit(f"serve-plant did not start: {plant.wait()}")
    burners = []
    if name == "load":
        burners = [multiprocessing.Process(target=_burn, daemon=True)
                   for _ in range(os.cpu_count() or 2)]
        for b in burners:
            b.start()
    cpu0, load0 = _cpu_times(), os.getloadavg()[0]
    out = folder / f"{name}-run"
    hil = _tdbs("hil", "elbow", "--plant", address, "--out", str(out), "--no-plots", *sets,
                *common, *([] if args.timeout is None else ["--timeout", str(args.timeout)]))
    text, err = hil.communicate()
    cpu1, load1 = _cpu_times(), os.getloadavg()[0]
    for b in burners:
        b.terminate()
    plant.wait(60)
    if not (out / "summary.json").exists():     # the loop stopped before its first period
        raise SystemExit(f"[{name}] tdbs hil wrote no run (exit {hil.returncode}): "
                         f"{err.strip().splitlines()[-1] if err.strip() else ''}")
    summary = json.loads((out / "summary.json").read_text())
    events = [json.loads(line) for line in (log / "events.jsonl").read_text().splitlines()]
    end = next((e for e in events if e["event"] == "session_end"), {})
    rt = summary["realtime"]
    offline = summary.get("offline") or {}
    busy = (None if cpu0 is None or cpu1 is None or cpu1[1] == cpu0[1]
            else (cpu1[0] - cpu0[0]) / (cpu1[1] - cpu0[1]))
    result = {
        "scenario": name, "exit_code": hil.returncode, "status": summary["status"],
        "message": summary["message"], "backend": summary["backend"]["controller"],
        "load_average_1min": [load0, load1], "cores_busy_fraction": busy,
        "realtime": rt, "plant": {k: end.get(k) for k in ("periods", "late", "behind",
                                                          "watchdog", "wall_s")},
        "errors_m": {k: summary.get(k) for k in ("max_error_m", "rms_error_m",
                                                 "max_error_after_transient_m")},
        "offline_errors_m": {k: offline.get(k) for k in ("max_error_m", "rms_error_m",
                                                         "max_error_after_transient_m")},
        "ratio": offline.get("ratio"), "hil_output": text.strip().splitlines(),
    }
    period = float(args.period)
    ratios = [r for r in (offline.get("ratio") or {}).values() if r is not None]
    result["targets"] = {
        "on_time_at_least_99.9%": (rt["on_time_fraction"] or 0) >= 0.999,
        "drift_within_a_period": abs(rt["drift_s"]) < period,
        "errors_within_10%_of_offline": bool(ratios) and all(abs(r - 1) <= 0.1 for r in ratios),
    }
    if hil.returncode not in (0, 15):
        result["stderr"] = err.strip()
    return result


def report(r: dict) -> None:
    rt = r["realtime"]
    busy = r["cores_busy_fraction"]
    print(f"\n[{r['scenario']}] status {r['status']} (exit {r['exit_code']}), controller "
          f"{r['backend']}, {rt.get('scheduler')}; load average "
          f"{r['load_average_1min'][0]:.2f} -> {r['load_average_1min'][1]:.2f}, cores busy "
          + (f"{100 * busy:.0f} %" if busy is not None else "?") + " during the run")
    if r["message"]:
        print(f"  {r['message']}")
    on_time = rt["on_time_fraction"]
    print(f"  periods {rt['periods']}, on time "
          + (f"{100 * on_time:.3f} %" if on_time is not None else "-")
          + f", missed {rt['missed']} (lost samples {rt['lost_samples']}), overruns "
            f"{rt['overruns']}; plant: late {r['plant']['late']}, behind "
            f"{r['plant']['behind']}, watchdog {r['plant']['watchdog']}")
    print(f"  wall {rt['wall_s']:.4f} s for {rt['periods_span_s']:.4f} s of periods: drift "
          f"{1e3 * rt['drift_s']:+.3f} ms")
    for key in ("latency", "jitter", "compute"):
        f = rt[key]
        if f["p50_s"] is not None:
            print(f"  {key:8s} [µs]: p50 {1e6 * f['p50_s']:.0f}, p99 {1e6 * f['p99_s']:.0f}, "
                  f"p99.9 {1e6 * f['p99_9_s']:.0f}, max {1e6 * f['max_s']:.0f}")
    for key, value in r["errors_m"].items():
        off = r["offline_errors_m"].get(key)
        if value is not None:
            print(f"  {key}: {1e3 * value:.4g} mm" + (f" (offline {1e3 * off:.4g} mm)"
                                                    if off is not None else ""))
    print("  targets: " + ", ".join(f"{k} {'yes' if v else 'NO'}"
                                    for k, v in r["targets"].items()))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenarios", nargs="+", default=["idle", "load"],
                   choices=("idle", "load"), help="idle: the machine as it is; load: a "
                   "process burning each core as well")
    p.add_argument("--duration", type=float, default=10.0, help="run length [s]")
    p.add_argument("--period", default="0.001", help="control period [s] (default 1 kHz)")
    p.add_argument("--priority", type=int, help="SCHED_FIFO priority of both ends")
    p.add_argument("--watchdog", type=float, help="the plant's watchdog [s] (default 3 "
                   "periods)")
    p.add_argument("--timeout", type=int, help="the loop's timeout [periods] (default 3)")
    p.add_argument("--quick", action="store_true", help="0.5 s at 10 ms, for the smoke test")
    p.add_argument("--out", type=Path, help="results folder (default benchmarks/results)")
    args = p.parse_args()
    if args.quick:
        args.duration, args.period, args.scenarios = 0.5, "0.01", ["idle"]
        args.watchdog, args.timeout = args.watchdog or 0.5, args.timeout or 50
    info = machine()
    info["nice"] = os.nice(0)
    print_machine(info)
    print(f"niceness {info['nice']}; {args.duration:g} s at a period of {args.period} s, "
          f"priority {args.priority}, watchdog {args.watchdog or '3 periods'}, timeout "
          f"{args.timeout or 3} periods")
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.scenarios:
            results.append(scenario(name, args, Path(tmp)))
            report(results[-1])
            time.sleep(1.0)
    for r in results:
        r.pop("hil_output", None)
    write_results("realtime", {"machine": info, "settings": {
        "duration_s": args.duration, "period_s": float(args.period), "priority": args.priority,
        "watchdog_s": args.watchdog, "timeout_periods": args.timeout},
        "scenarios": results}, args.out)


if __name__ == "__main__":
    main()
