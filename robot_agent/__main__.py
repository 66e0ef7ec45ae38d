"""python -m robot_agent --id K: one robot brain in its own process.

The memory cap (RLIMIT_DATA) is set first thing, before numpy or Zenoh are
imported, so everything the process ever allocates counts against it. A robot
that exceeds it exits with code 86 and says so on stderr.

A robot has a single link, to its router, and receives on it as one task: one
Zenoh receive thread serves it (Zenoh starts two here by default).
"""

import argparse
import os
import resource
import sys

from protocol.process import BRAIN_FAULT_EXIT, MEMORY_EXIT, exit_on_sigterm, lower_priority  # (no zenoh)
from protocol.timing import LEASE_MS, SERVER_TIMEOUT_S, WORLD_GRACE_S, Clock  # (nor this)

# RLIMIT_DATA counts reserved private address space, thread stacks included: a robot
# reserves ~110-120 MiB (8 threads) of which ~20 MiB is really used (docs/robot_memory.md)
DEFAULT_CAP_MIB = 192
# read by Zenoh's runtime when it starts (a user's own ZENOH_RUNTIME wins): one receiving
# worker thread a robot, not a pool; at 256 robots on two cores that lowers the start-up
# burst's wake-to-answer p99
RUNTIME = "(rx: (worker_threads: 1))"


def _cap(mib: int) -> None:
    limit = mib * 1024 * 1024
    resource.setrlimit(resource.RLIMIT_DATA, (limit, limit))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m robot_agent", description=__doc__)
    ap.add_argument("--id", type=int, required=True, dest="robot_id")
    ap.add_argument("--run", required=True)
    ap.add_argument("--scenario-json", required=True, metavar="FILE")
    ap.add_argument("--restarts", type=int, default=0, help="how often this body was rebooted")
    ap.add_argument("--server-timeout", type=float, default=SERVER_TIMEOUT_S)
    ap.add_argument("--world-grace", type=float, default=WORLD_GRACE_S, help="seconds to outlive an unreachable world")
    ap.add_argument(
        "--clock",
        type=Clock,
        choices=list(Clock),
        default=Clock.LOCKSTEP,
        help="the world's clock (paced: never wait on the server at a wake)",
    )
    ap.add_argument("--mem-mib", type=int, default=DEFAULT_CAP_MIB, help="RLIMIT_DATA cap in MiB (0: none)")
    ap.add_argument(
        "--nice", type=int, default=0, help="lower this process's CPU priority by N (the launcher's --robot-nice)"
    )
    ap.add_argument(
        "--fault-alloc-mib", type=int, default=0, help="fault injection: try to allocate this much at the first wake"
    )
    ap.add_argument("--controller", metavar="MODULE:CLASS", help="the class the launcher resolved the algorithm to")
    ap.add_argument("--result", metavar="FILE", help="write the robot's counters here at exit ({boot}: its boot id)")
    ap.add_argument("--mode", default="client")
    ap.add_argument("--connect", action="append", default=[])
    ap.add_argument("--listen", action="append", default=[])
    ap.add_argument("--lease-ms", type=int, default=LEASE_MS)
    args = ap.parse_args(argv)
    if args.mem_mib:
        _cap(args.mem_mib)
    if args.nice > 0:
        lower_priority(args.nice)
    exit_on_sigterm()
    os.environ.setdefault("ZENOH_RUNTIME", RUNTIME)  # before Zenoh is imported
    session = node = None
    try:
        import json

        from protocol.keys import Keys
        from protocol.scenario import scenario_from_mapping
        from protocol.session import open_session, watch_parent
        from robot_agent.node import RobotNode

        with open(args.scenario_json) as f:
            scenario = scenario_from_mapping(json.load(f))
        if args.controller:
            from robot_agent.registry import preload

            preload(scenario.algorithm, args.controller)
        watch_parent()
        session = open_session(args)
        node = RobotNode(
            session,
            Keys(args.run),
            scenario,
            args.robot_id,
            args.restarts,
            args.server_timeout,
            clock=args.clock,
            world_grace_s=args.world_grace,
        )
        node.run(fault_alloc_mib=args.fault_alloc_mib)
        return BRAIN_FAULT_EXIT if node.machine.fault is not None else 0
    except MemoryError:
        if node is not None:
            node.machine.ran_out_of_memory(args.mem_mib)
        print(
            f"robot {args.robot_id}: memory cap of {args.mem_mib} MiB (RLIMIT_DATA) exceeded",
            file=sys.stderr,
            flush=True,
        )
        return MEMORY_EXIT
    finally:
        if node is not None:
            if args.result:  # first: closing the session may outlast the launcher's grace on a busy machine
                from protocol.record import write_json

                # one file per boot: a restarted robot's keeps its predecessor's
                write_json(args.result.replace("{boot}", str(node.machine.boot_id)), node.report())
            node.close()
        if session is not None:
            session.close()


if __name__ == "__main__":
    from protocol.process import exit_now  # (imports no zenoh)

    exit_now(main)
