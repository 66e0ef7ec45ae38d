"""Linux network namespaces standing in for hosts on one machine (needs root): the
layout of deploy/three_hosts.toml, for its tests and the hosts benchmark.

The first namespace holds a bridge, ``br0``, with ``<subnet>.1``; each other one a veth
(``fh1``, ``fh2``, ...) onto it with ``<subnet>.2``, ``<subnet>.3``, ... Taking a veth
down cuts that host off, as a partition does (its link in the deployment file).
"""

from __future__ import annotations

import contextlib
import os
import subprocess
from collections.abc import Iterator


class NamespaceError(RuntimeError):
    """A step of making the namespaces failed."""


class NoNamespaces(NamespaceError):
    """This machine cannot make namespaces at all (no root, or a kernel that refuses)."""


def ip(*args: str, ns: str | None = None) -> subprocess.CompletedProcess:
    cmd = (["ip", "netns", "exec", ns] if ns else []) + ["ip", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=10)


def _must(done: subprocess.CompletedProcess) -> None:
    if done.returncode != 0:
        raise NamespaceError(f"{' '.join(done.args)}: {done.stderr.strip()}")


def remove(names: tuple[str, ...] | list[str]) -> None:
    """Delete the namespaces (those that exist; their links go with them)."""
    for n in names:
        ip("netns", "del", n)


def make_bridged(names: tuple[str, ...] | list[str], subnet: str) -> None:
    """The namespaces ``names`` on one bridge in the first, addresses ``<subnet>.1, .2, ...``."""
    if os.geteuid() != 0:
        raise NoNamespaces("network namespaces need root")
    remove(names)
    hub = names[0]
    made = ip("netns", "add", hub)
    if made.returncode != 0:
        raise NoNamespaces(f"this machine refuses network namespaces: {made.stderr.strip()}")
    for n in names[1:]:
        _must(ip("netns", "add", n))
    _must(ip("link", "add", "br0", "type", "bridge", ns=hub))
    _must(ip("addr", "add", f"{subnet}.1/24", "dev", "br0", ns=hub))
    _must(ip("link", "set", "br0", "up", ns=hub))
    for n in names:
        _must(ip("link", "set", "lo", "up", ns=n))
    for i, n in enumerate(names[1:], start=1):
        _must(ip("link", "add", f"fh{i}b", "netns", hub, "type", "veth", "peer", "name", f"fh{i}", "netns", n))
        _must(ip("link", "set", f"fh{i}b", "master", "br0", ns=hub))
        _must(ip("link", "set", f"fh{i}b", "up", ns=hub))
        _must(ip("addr", "add", f"{subnet}.{i + 1}/24", "dev", f"fh{i}", ns=n))
        _must(ip("link", "set", f"fh{i}", "up", ns=n))


@contextlib.contextmanager
def bridged(names: tuple[str, ...] | list[str], subnet: str) -> Iterator[None]:
    """``make_bridged`` for the duration of a ``with`` block, removed after it."""
    try:
        make_bridged(names, subnet)
        yield
    finally:
        remove(names)


def main(argv: list[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(
        prog="python -m deploy.namespaces",
        description="Make (up) or remove (down) network namespaces on one bridge, standing in for hosts.",
    )
    ap.add_argument("action", choices=("up", "down"))
    ap.add_argument("names", nargs="+", help="the namespaces; the first holds the bridge")
    ap.add_argument("--subnet", default="10.213.78", help="the first three octets (default: three_hosts.toml's)")
    args = ap.parse_args(argv)
    if args.action == "down":
        remove(args.names)
        return 0
    try:
        make_bridged(args.names, args.subnet)
    except NamespaceError as exc:
        print(f"python -m deploy.namespaces: {exc}", flush=True)
        remove(args.names)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
