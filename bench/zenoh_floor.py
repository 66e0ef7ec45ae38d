"""The floor under a lockstep deployment's speed: what Zenoh's own wake and answer cost
on this machine, with nothing of ours around them (figures, not tests).

A world process (the router, as in ``forage up``) publishes a 60-byte wake to one of
``K`` robot processes in turn (express, on the robot's own key, as ``world/node.py``
does) and waits for its 60-byte answer (published by the robot from its main thread,
as ``robot_agent/node.py`` does in lockstep); the CPU time of the world and of all the
robot processes over ``--trips`` round trips, after a warm-up, gives the cost of one
wake's two messages with no codec, no validation, no brain and no world.

A lockstep run's speed can be no more than ``cores * simulated_s / (wakes * cpu)``:
its wakes, each costing at least this CPU, shared among the machine's cores. The last
line says what that bound is for the default scenario (70,880 wakes in its
2,804 simulated s, CPFA, seed 3: ``forage up --algorithm cpfa --seed 3 --json``'s
``counters.wakes``; pass another run's with ``--wakes`` and ``--sim-s``).

Beside it, ``--lockstep`` runs the default scenario as a local lockstep ``forage up``
(CPFA, seed 3) and reads the CPU time of all its processes (world, server, robots)
twice while the clock runs, from 10 % to 90 % of its ticks; the in-process engine,
which wakes the same brains at the same ticks, counts the wakes between the two: the
CPU a lockstep wake costs in all, against the floor's.

``--link unix`` (the default) is the Unix socket a local ``forage up``'s robots connect
through; ``--link tcp`` the loopback TCP port other machines use.

    python bench/zenoh_floor.py [--robots 1,16] [--trips 5000] [--runs 3] [--link unix|tcp]
                                [--lockstep]
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import zenoh

PAYLOAD = b"x" * 60
WARMUP = 300


def config(listen: str | None = None, connect: str | None = None) -> zenoh.Config:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"router"' if listen else '"client"')
    if listen:
        conf.insert_json5("listen/endpoints", f'["{listen}"]')
    if connect:
        conf.insert_json5("connect/endpoints", f'["{connect}"]')
    conf.insert_json5("scouting/multicast/enabled", "false")
    return conf


def robot(endpoint: str, me: int) -> None:
    """Answer each wake from the main thread, as a lockstep robot does."""
    session = zenoh.open(config(connect=endpoint))
    pub = session.declare_publisher(f"bench/cmd/{me}", express=True)
    inbox: queue.Queue[bytes] = queue.Queue()
    handler = zenoh.handlers.Callback(lambda s: inbox.put(s.payload.to_bytes()), None, indirect=False)
    kept = (
        session.declare_subscriber(f"bench/wake/{me}", handler),
        session.liveliness().declare_token(f"bench/alive/{me}"),
    )
    while kept:  # the subscriber and token live as long as they are referenced
        pub.put(inbox.get())


def cpu_s(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def one_run(k: int, trips: int, link: str) -> tuple[float, float, float]:
    """(wall, world CPU, robots' CPU) a round trip, in microseconds."""
    if link == "unix":
        endpoint = f"unixsock-stream/{tempfile.mkdtemp(prefix='zfloor-')}/router.sock"
    else:
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            endpoint = f"tcp/127.0.0.1:{s.getsockname()[1]}"
    session = zenoh.open(config(listen=endpoint))
    pubs = [session.declare_publisher(f"bench/wake/{i}", express=True) for i in range(k)]
    got = threading.Event()
    answers = session.declare_subscriber(
        "bench/cmd/*", zenoh.handlers.Callback(lambda s: got.set(), None, indirect=False)
    )
    procs = [subprocess.Popen([sys.executable, __file__, "--robot", endpoint, str(i)]) for i in range(k)]
    try:
        deadline = time.monotonic() + 60
        while len(list(session.liveliness().get("bench/alive/*", timeout=2.0))) < k:
            if time.monotonic() > deadline:
                raise TimeoutError("the robot processes did not come up")
            time.sleep(0.2)

        def trip(i: int) -> None:
            got.clear()
            pubs[i % k].put(PAYLOAD)
            if not got.wait(5.0):
                raise TimeoutError("no answer in 5 s")

        for i in range(WARMUP):
            trip(i)
        r0, w0, t0 = sum(cpu_s(p.pid) for p in procs), time.process_time(), time.perf_counter()
        for i in range(trips):
            trip(i)
        r1, w1, t1 = sum(cpu_s(p.pid) for p in procs), time.process_time(), time.perf_counter()
    finally:
        answers.undeclare()
        for p in procs:
            p.kill()
            p.wait()
        session.close()
    return (t1 - t0) / trips * 1e6, (w1 - w0) / trips * 1e6, (r1 - r0) / trips * 1e6


def lockstep_cpu_a_wake(time_limit_s: float) -> tuple[float, float]:
    """(CPU microseconds a wake, summed over the run's processes; the run's speed) of a
    local lockstep forage up of the default scenario, CPFA, seed 3."""
    import psutil

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from experiments.engine import Trial
    from protocol.scenario import Scenario

    sc = Scenario(algorithm="cpfa", seed=3, time_limit_s=time_limit_s)
    trial, wakes = Trial(sc), {}  # the same brains woken at the same ticks as in lockstep
    while not trial.finished:
        wakes[trial.world.tick] = trial.world.tally.wakes
        trial.tick()
    ticks = trial.world.tick
    run_dir = Path(tempfile.mkdtemp(prefix="zfloor-run-"))
    argv = [sys.executable, "-m", "forage", "up", "--algorithm", "cpfa", "--seed", "3", "--time-limit",
            str(time_limit_s), "--no-dash", "--json", "--run-dir", str(run_dir)]  # fmt: skip
    launcher = subprocess.Popen(argv, stdout=subprocess.PIPE, cwd=Path(__file__).resolve().parents[1])
    marks: list[tuple[int, float]] = []  # (tick, CPU of all the run's processes) at 10 % and 90 %
    while launcher.poll() is None and len(marks) < 2:
        tick = _tick(run_dir)
        if tick is not None and tick >= (0.1, 0.9)[len(marks)] * ticks:
            cpu = 0.0
            for child in psutil.Process(launcher.pid).children(recursive=True):
                try:
                    t = child.cpu_times()
                    cpu += t.user + t.system
                except psutil.Error:
                    pass
            marks.append((_tick(run_dir) or tick, cpu))
        time.sleep(0.05)
    out, _ = launcher.communicate()
    record = json.loads(out)
    (t0, c0), (t1, c1) = marks
    return (c1 - c0) / (wakes[t1] - wakes[t0]) * 1e6, record["sim_time_s"] / record["wall_s"]


def _tick(run_dir: Path) -> int | None:
    for path in run_dir.glob("**/progress.json"):
        try:
            return json.loads(path.read_text()).get("tick")
        except (OSError, ValueError):
            return None
    return None


def main() -> None:
    if len(sys.argv) == 4 and sys.argv[1] == "--robot":
        robot(sys.argv[2], int(sys.argv[3]))
        return
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--robots", default="1,16")
    ap.add_argument("--trips", type=int, default=5000)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--wakes", type=int, default=70_880, help="a lockstep run's wakes (its counters.wakes)")
    ap.add_argument("--sim-s", type=float, default=2804.0, help="that run's simulated seconds")
    ap.add_argument("--link", choices=("unix", "tcp"), default="unix")
    ap.add_argument("--lockstep", action="store_true", help="and a lockstep forage up's CPU a wake beside it")
    args = ap.parse_args()
    cores = os.cpu_count() or 1
    print(
        f"a wake and its answer through Zenoh ({args.link}), nothing else; {cores} cores; medians of {args.runs} runs"
    )
    sizes = [int(x) for x in args.robots.split(",")]
    floors: dict[int, list] = {k: [] for k in sizes}
    runs = []  # lockstep (CPU a wake, speed), each run just after the floors it is set beside
    for _ in range(args.runs):
        for k in sizes:
            floors[k].append(one_run(k, args.trips, args.link))
        if args.lockstep:
            runs.append(lockstep_cpu_a_wake(3000.0))
    print(f"{'robots':>6} {'wall us':>8} {'world CPU us':>12} {'robots CPU us':>13} {'CPU us a wake':>13} {'bound':>8}")
    for k in sizes:
        wall, world, robots = (statistics.median(r[i] for r in floors[k]) for i in range(3))
        bound = cores * args.sim_s / (args.wakes * (world + robots) * 1e-6)
        print(f"{k:>6} {wall:>8.0f} {world:>12.0f} {robots:>13.0f} {world + robots:>13.0f} {bound:>7.0f}x")
    print(f"bound: {cores} cores x {args.sim_s:g} simulated s / ({args.wakes:,} wakes x the CPU of one)")
    if runs:
        cpu, speed = statistics.median(g[0] for g in runs), statistics.median(g[1] for g in runs)
        each = ", ".join(f"{c:.0f} us at {v:.0f}x" for c, v in runs)
        print(f"lockstep forage up, 16 robot processes: {cpu:.0f} us of CPU a wake in all, {speed:.0f}x ({each})")
        if 16 in floors:
            ratios = [g[0] / (f[1] + f[2]) for g, f in zip(runs, floors[16], strict=True)]
            print("its CPU a wake over the floor's (16 robots), run by run: " + ", ".join(f"{r:.2f}" for r in ratios))


if __name__ == "__main__":
    main()
