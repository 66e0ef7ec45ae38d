"""What spreading a run over hosts costs (figures, not tests; needs root).

For 16 and 64 robots: lockstep speed (simulated s per wall s) and the paced 1x
wake-to-answer p99, each the median of --runs runs, on three set-ups measured in the
same run:

* one host: ``forage up``'s own set-up, the world's router and a Unix socket;
* two namespace hosts, direct: world and server on one, the robots on the other, every
  robot a client of the world's router over TCP (deploy/netns_two_hosts.toml's shape);
* two namespace hosts, a router per host: the same split, the robots on their host's
  router over a Unix socket, the two routers linked by mutual TLS (the default
  topology, deploy/three_hosts.toml's shape, with each host's own ``forage host``).

The namespaces share this machine's two cores: this measures the overhead of the extra
hops and processes, not the capacity more machines would add. Ratios are to the one-host
figure of the same run.

    sudo python bench/hosts_overhead.py [--counts 16,64] [--runs 3] [--lockstep-s 600] [--paced-s 20]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from bench.reference import line as reference  # noqa: E402
from deploy import namespaces  # noqa: E402
from deploy.certs import make_certs  # noqa: E402
from deploy.deployment import load_deployment  # noqa: E402
from deploy.launcher import Launcher  # noqa: E402
from deploy.run import run_deployment  # noqa: E402
from protocol.scenario import Scenario  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
NS = ("forage-b0", "forage-b1")
SUBNET = "10.213.79"
HUB = f"{SUBNET}.1:7447"
FIELDS = ("algorithm", "robots", "arena_m", "resources", "seed", "time_limit_s")


def scenario(n: int, seconds: float, seed: int) -> Scenario:
    arena = max(14.0, 14.0 * (n / 16) ** 0.5)  # the paper's robot density
    return Scenario(robots=n, arena_m=arena, resources=3 * n, seed=seed, time_limit_s=seconds)


def one_host(sc: Scenario, clock: str, work: Path) -> dict:
    return run_deployment(Launcher(sc, clock=clock, speed=1.0))


def direct(sc: Scenario, clock: str, work: Path) -> dict:
    f = work / "direct.toml"
    f.write_text(
        '[run]\ntopology = "direct"\n'
        f'[[hosts]]\nname = "arena"\nnetns = "{NS[0]}"\nruns = ["world", "server"]\n'
        f'listen = ["tcp/{HUB}"]\nconnect = ["tcp/{HUB}"]\n'
        f'[[hosts]]\nname = "swarm"\nnetns = "{NS[1]}"\nruns = ["robots"]\nconnect = ["tcp/{HUB}"]\n'
    )
    return run_deployment(Launcher(sc, clock=clock, speed=1.0, deployment=load_deployment(f)))


def router_per_host(sc: Scenario, clock: str, work: Path) -> dict:
    (work / "scenario.toml").write_text("".join(f"{k} = {json.dumps(getattr(sc, k))}\n" for k in FIELDS))
    f = work / "routers.toml"
    f.write_text(
        f'[run]\nname = "bench-{os.getpid()}"\nscenario = "scenario.toml"\nclock = "{clock}"\n'
        f'[[hosts]]\nname = "arena"\nnetns = "{NS[0]}"\nruns = ["world", "server"]\nlisten = ["tls/{HUB}"]\n'
        f'[[hosts]]\nname = "swarm"\nnetns = "{NS[1]}"\nrobots = "0-"\nconnect = ["tls/{HUB}"]\n'
    )
    make_certs(load_deployment(f))
    agents = []
    for host, ns in zip(("arena", "swarm"), NS):
        argv = ["ip", "netns", "exec", ns, sys.executable, "-m", "forage", "host", "--deploy", str(f)]
        argv += ["--host", host, "--run-dir", str(work / host), "--json"]
        log = open(work / f"{host}.agent.log", "ab")
        agents.append(subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=log, cwd=ROOT))
    outs = [proc.communicate(timeout=1200)[0] for proc in agents]
    if any(proc.returncode for proc in agents):
        raise RuntimeError(f"an agent failed; see {work}/*.agent.log")
    return json.loads(outs[0])


SETUPS: dict[str, Callable[[Scenario, str, Path], dict]] = {
    "one host": one_host,
    "two hosts, direct": direct,
    "two hosts, router per host": router_per_host,
}


def measure(n: int, clock: str, seconds: float, runs: int) -> dict[str, float]:
    """Median figure per set-up: lockstep speed, or paced p99 in ms."""
    got: dict[str, list[float]] = {name: [] for name in SETUPS}
    for run in range(runs):
        for name, setup in SETUPS.items():  # interleaved, so a drift hits all alike
            with tempfile.TemporaryDirectory(prefix="forage-bench-") as work:
                rec = setup(scenario(n, seconds, run), clock, Path(work))
            c = rec["counters"]
            lost = c.get("deaths", 0) + c.get("stalls", 0)
            if clock == "lockstep":
                figure = rec["sim_time_s"] / rec["wall_s"]
                text = f"{rec['sim_time_s']:.0f} sim s in {rec['wall_s']:.1f} s = {figure:.1f}x"
            else:
                figure = c["latency_p99_ms"]
                text = f"p50 {c['latency_p50_ms']} ms, p99 {figure} ms, tick lag p99 {c.get('tick_lag_p99_ms')} ms"
            got[name].append(figure)
            print(f"  {clock}, {n} robots, {name}, run {run + 1}: {text}; stalls+deaths {lost}", flush=True)
    return {name: statistics.median(v) for name, v in got.items()}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--counts", default="16,64")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--lockstep-s", type=float, default=600.0, help="simulated seconds of each lockstep run")
    ap.add_argument("--paced-s", type=float, default=20.0, help="simulated (= wall) seconds of each paced run")
    args = ap.parse_args()
    print(reference(), flush=True)
    table = []
    try:
        with namespaces.bridged(NS, SUBNET):
            for n in [int(x) for x in args.counts.split(",") if x]:
                for clock, seconds in (("lockstep", args.lockstep_s), ("paced", args.paced_s)):
                    med = measure(n, clock, seconds, args.runs)
                    base = med["one host"]
                    for name, v in med.items():
                        unit = "x real time" if clock == "lockstep" else "ms p99"
                        table.append(f"| {n} | {clock} | {name} | {v:.1f} {unit} | {v / base:.2f} |")
    except namespaces.NoNamespaces as exc:
        print(f"cannot run: {exc}", file=sys.stderr)
        return 1
    print(f"\nmedians of {args.runs} runs; ratio to one host in the same run (namespaces share 2 cores:")
    print("this is the overhead of the hops and processes, not the capacity of more machines)")
    print("| robots | clock | set-up | median | ratio |\n|---|---|---|---|---|")
    print("\n".join(table))
    print(reference(), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
