"""Across "machines": robots in one network namespace, world and server in another,
joined by a veth pair that the test creates and removes itself."""

import os
import shutil
import subprocess

import psutil
import pytest

from deploy.deployment import load_deployment
from deploy.launcher import Launcher
from deploy.run import run_deployment
from protocol.scenario import Scenario

# real processes, real Zenoh sessions; one worker at a time in these namespaces
pytestmark = [pytest.mark.distributed, pytest.mark.xdist_group("netns")]

NS = ("forage-arena", "forage-swarm")


def ip(*args, ns=None):
    cmd = (["ip", "netns", "exec", ns] if ns else []) + ["ip", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=10)


@pytest.fixture
def namespaces(root):
    if os.geteuid() != 0:
        pytest.skip("network namespaces need root")
    for n in NS:
        ip("netns", "del", n)
    made = ip("netns", "add", NS[0])
    if made.returncode != 0:
        pytest.skip(f"this machine refuses network namespaces: {made.stderr.strip()}")
    try:
        ip("netns", "add", NS[1])
        steps = [
            ("link", "add", "fa0", "netns", NS[0], "type", "veth", "peer", "name", "fs0", "netns", NS[1]),
        ]
        for step in steps:
            r = ip(*step)
            assert r.returncode == 0, r.stderr
        for ns, dev, addr in ((NS[0], "fa0", "10.213.77.1/30"), (NS[1], "fs0", "10.213.77.2/30")):
            for step in (("addr", "add", addr, "dev", dev), ("link", "set", dev, "up"), ("link", "set", "lo", "up")):
                r = ip(*step, ns=ns)
                assert r.returncode == 0, r.stderr
        yield load_deployment(root / "deploy" / "netns_two_hosts.toml")
    finally:
        for n in NS:
            ip("netns", "del", n)


def netns_of(pid: int) -> str:
    return os.readlink(f"/proc/{pid}/ns/net")


def test_robots_and_world_in_separate_namespaces(namespaces):
    seen = {}

    def look(launcher):
        # `ip netns exec` runs in the host namespace until it has entered the target and
        # exec'd the node, so only a pid that no longer runs `ip` says where the node lives.
        for c in launcher.children():
            if c.proc is None or c.name in seen:
                continue
            try:
                if psutil.Process(c.proc.pid).name() != "ip":
                    seen[c.name] = netns_of(c.proc.pid)
            except (OSError, psutil.Error):
                pass

    sc = Scenario(robots=3, arena_m=6.0, resources=4, seed=2, time_limit_s=400.0)  # where they run, not the end
    launcher = Launcher(sc, deployment=namespaces)
    record = run_deployment(launcher, on_tick=look, callback_errors="raise")
    assert record["collected"] >= 1 and record["sim_time_s"] == sc.time_limit_s
    here = netns_of(os.getpid())
    assert seen["world"] == seen["server"] != here
    assert {seen[f"robot-{i}"] for i in range(3)} == {seen["robot-0"]} != {seen["world"]}
    assert not [p for p in psutil.process_iter(["cmdline"]) if launcher.run in " ".join(p.info["cmdline"] or [])]


def test_partition_and_real_packet_loss_between_namespaces(namespaces):
    if shutil.which("nft") is None:
        pytest.skip("nftables is not installed (apt-get install nftables): no real packet loss")
    sc = Scenario(robots=3, arena_m=6.0, resources=4, seed=3).with_overrides(
        **{"faults.nft_loss": 0.02, "faults.partition_at_s": 100.0, "faults.partition_s": 30.0}
    )
    launcher = Launcher(sc, deployment=namespaces)
    record = run_deployment(launcher)
    assert record["collected"] == 4
    assert record["faults"]["skipped"] == []
    assert record["counters"]["conserved"] and record["processes"]["orphans"] == 0


def test_network_faults_without_namespaces_say_why_they_are_skipped():
    # the plan is judged at the start: a short run shows it
    sc = Scenario(robots=2, arena_m=6.0, resources=2, seed=1, time_limit_s=100.0)
    record = run_deployment(Launcher(sc.with_overrides(**{"faults.partition_s": 10.0})))
    assert record["sim_time_s"] >= 100.0 and record["counters"]["conserved"]
    assert "network-namespace deployment" in record["faults"]["skipped"][0]
