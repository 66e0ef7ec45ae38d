"""Who may say what: the run's identities, their credentials, and the router's rules.

Every process has an identity: a Zenoh ``usrpwd`` user of its host's router. Across
hosts the rules have a second level: the world's router knows each other host by its
certificate's common name and lets it say only what the identities it runs may say.
``RIGHTS`` gives each role only the keys it needs, in both directions: ``ingress`` is
what it may send, ``egress`` what the router may hand it (a declared publisher needs to
see its subscribers' declarations, a querier its queryable's). Everything else is
denied. The same table builds the routers' ``access_control`` configuration and the
table in docs/protocol.md. No Zenoh here.
"""

from __future__ import annotations

import os
import secrets
from dataclasses import dataclass
from pathlib import Path

from protocol.codec import MAX_BYTES

ENV = "FORAGE_AUTH"  # a process's own "user:password" (the environment is private to its user)
WORLD, SERVER, LAUNCHER, OBSERVER = "world", "server", "launcher", "observer"
INGRESS, EGRESS = "ingress", "egress"
# (flow, messages, keys under swarm/<run>/); {r} is the robot's own id, {h} its host's name
Right = tuple[str, tuple[str, ...], tuple[str, ...]]
RIGHTS: dict[str, tuple[Right, ...]] = {
    "robot": (
        (INGRESS, ("put",), ("robot/{r}/cmd",)),
        (INGRESS, ("declare_subscriber",), ("robot/{r}/wake",)),
        (INGRESS, ("query",), ("server/upload/{r}",)),
        (INGRESS, ("liveliness_token",), ("alive/robot/{r}/*",)),
        (INGRESS, ("declare_liveliness_subscriber", "liveliness_query"), ("alive/world",)),
        (EGRESS, ("put",), ("robot/{r}/wake",)),
        (EGRESS, ("reply",), ("server/upload/{r}",)),
        (EGRESS, ("declare_subscriber",), ("robot/*/cmd",)),
        (EGRESS, ("declare_queryable",), ("server/upload/*",)),
        (EGRESS, ("liveliness_token",), ("alive/world",)),
    ),
    SERVER: (
        (INGRESS, ("declare_queryable",), ("server/upload/*", "server/tick")),
        (INGRESS, ("reply",), ("server/upload/*", "server/tick")),
        (INGRESS, ("put",), ("server/grid",)),
        (INGRESS, ("query",), ("world/truth",)),
        (INGRESS, ("liveliness_token",), ("alive/server",)),
        (INGRESS, ("declare_liveliness_subscriber", "liveliness_query"), ("alive/world",)),
        (EGRESS, ("query",), ("server/upload/*", "server/tick")),
        (EGRESS, ("reply",), ("world/truth",)),
        (EGRESS, ("declare_queryable",), ("world/truth",)),
        # any subscription that takes the grid, an observer's swarm/<run>/** too: a client
        # sends a put only where the router has told it of a subscriber
        (EGRESS, ("declare_subscriber",), ("**",)),
        (EGRESS, ("liveliness_token",), ("alive/world",)),
    ),
    # the world is the router: its own session is not a remote face, so these rules
    # matter only where it is not (kept complete for the table and for other hosts)
    WORLD: (
        (INGRESS, ("put",), ("robot/*/wake", "world/telemetry")),
        (INGRESS, ("declare_subscriber",), ("robot/*/cmd",)),
        (INGRESS, ("query",), ("server/tick",)),
        (INGRESS, ("declare_queryable", "reply"), ("world/truth",)),
        (INGRESS, ("liveliness_token",), ("alive/world",)),
        (INGRESS, ("declare_liveliness_subscriber", "liveliness_query"), ("alive/robot/*/*", "alive/server")),
        (EGRESS, ("put",), ("robot/*/cmd",)),
        (EGRESS, ("query",), ("world/truth",)),
        (EGRESS, ("reply",), ("server/tick",)),
        (EGRESS, ("declare_queryable",), ("server/tick",)),
        (EGRESS, ("declare_subscriber",), ("robot/*/wake", "world/telemetry")),
        (EGRESS, ("liveliness_token",), ("alive/robot/*/*", "alive/server")),
    ),
    # a host's launcher (its agent): its process table out; the run's progress, the other
    # hosts' tables and who is alive in
    LAUNCHER: (
        (INGRESS, ("put",), ("launcher/procs/{h}",)),
        (INGRESS, ("declare_subscriber",), ("world/telemetry", "server/grid", "launcher/procs/*")),
        (INGRESS, ("declare_liveliness_subscriber", "liveliness_query"), ("alive/robot/*/*", "alive/world")),
        (EGRESS, ("put",), ("world/telemetry", "server/grid", "launcher/procs/*")),
        (EGRESS, ("declare_subscriber",), ("**",)),  # as the server's: any that takes its table
        (EGRESS, ("liveliness_token",), ("alive/robot/*/*", "alive/world")),
    ),
    # forage dash and any outside client: it only listens. It may subscribe to anything under
    # the run (swarm/<run>/** too) and is sent only these three keys; robot liveliness stays
    # closed to it (its keys carry boot ids)
    OBSERVER: (
        (INGRESS, ("declare_subscriber",), ("**",)),
        (EGRESS, ("put",), ("world/telemetry", "server/grid", "launcher/procs/*")),
    ),
}


LOCAL_HOST = "local"  # the host name of a one-machine run


def robot_identity(robot_id: int) -> str:
    return f"robot-{robot_id}"


def identities(robots: int | list[int], roles: tuple[str, ...] = (WORLD, SERVER)) -> list[str]:
    """The identities of a host that runs ``roles`` and ``robots`` (a count: robots 0 to
    n-1; or the ids), with its launcher and an observer."""
    ids = range(robots) if isinstance(robots, int) else robots
    return [*roles, LAUNCHER, OBSERVER, *(robot_identity(r) for r in ids)]


def _role(identity: str) -> tuple[str, int | None]:
    if identity.startswith("robot-"):
        return "robot", int(identity.removeprefix("robot-"))
    return identity, None


def rights_of(identity: str, prefix: str, host: str = LOCAL_HOST) -> list[Right]:
    """The identity's rights with its keys spelt out under ``prefix`` (swarm/<run>)."""
    role, rid = _role(identity)
    return [
        (flow, messages, tuple(f"{prefix}/{k.format(r=rid, h=host)}" for k in keys))
        for flow, messages, keys in RIGHTS[role]
    ]


def host_common_name(host: str) -> str:
    """The common name of a host's certificate (and its router's user at the world's)."""
    return f"host-{host}"


def access_control(
    prefix: str, local: list[str], host: str = LOCAL_HOST, remote: dict[str, list[str]] | None = None
) -> dict:
    """A router's ``access_control`` section: deny by default; each of the ``local``
    identities (users of this router, on host ``host``) its rights; and each ``remote``
    host (by its certificate's common name) the rights of the identities it runs, so a
    host can speak only for its own robots. A rule two subjects share is written once."""
    rules: dict[Right, str] = {}
    subjects, policies = [], []

    def grant(subject: dict, rights: list[Right]) -> None:
        ids = []
        for right in rights:
            if right not in rules:
                rules[right] = f"r{len(rules)}"
            if rules[right] not in ids:
                ids.append(rules[right])
        subjects.append(subject)
        policies.append({"id": f"p-{subject['id']}", "rules": ids, "subjects": [subject["id"]]})

    for identity in local:
        grant({"id": identity, "usernames": [identity]}, rights_of(identity, prefix, host))
    for name, ids in (remote or {}).items():
        cn = host_common_name(name)
        grant({"id": cn, "cert_common_names": [cn]}, [r for i in ids for r in rights_of(i, prefix, name)])
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": [
            {"id": rid, "messages": list(messages), "flows": [flow], "permission": "allow", "key_exprs": list(keys)}
            for (flow, messages, keys), rid in rules.items()
        ],
        "subjects": subjects,
        "policies": policies,
    }


# each key's size caps below Python (Zenoh's low_pass_filter): a larger message is dropped
# by the router and by every session before a callback sees it. The filter counts a
# message's payload and attachment bytes and nothing else (measured with zenoh 1.10 for
# puts, queries and replies; tests/test_size_caps.py checks each kind). Most caps are the
# codec's exactly; an upload request may be REQUEST_HEADROOM times its codec cap, so that
# the server sees one a little too large and answers it too-large (and counts it) rather
# than leave its robot to wait out its timeout
REQUEST_HEADROOM = 8
SIZE_CAPS = (  # (key under swarm/<run>/, messages, codec kind, bytes the filter lets by)
    ("robot/*/wake", ("put",), "wake", MAX_BYTES["wake"]),
    ("robot/*/cmd", ("put",), "cmd", MAX_BYTES["cmd"]),
    ("server/upload/*", ("query",), "request", REQUEST_HEADROOM * MAX_BYTES["request"]),
    ("server/upload/*", ("reply",), "reply", MAX_BYTES["reply"]),
    ("server/tick", ("query",), "tick_end", MAX_BYTES["tick_end"]),
    ("server/tick", ("reply",), "tick_done", MAX_BYTES["tick_done"]),
    ("world/truth", ("query",), "truth_query", MAX_BYTES["truth_query"]),
    ("world/truth", ("reply",), "truth", MAX_BYTES["truth"]),
    ("world/telemetry", ("put",), "telemetry", MAX_BYTES["telemetry"]),
    ("server/grid", ("put",), "grid", MAX_BYTES["grid"]),
    ("launcher/procs/*", ("put",), "procs", MAX_BYTES["procs"]),
)
# every session's cap on any one message: above the largest legitimate one (1 MiB telemetry)
MAX_MESSAGE_BYTES = max(MAX_BYTES.values()) + (1 << 18)


def size_filters(prefix: str) -> list[dict]:
    return [
        {
            "id": f"cap-{i}",
            "flows": [INGRESS, EGRESS],
            "messages": list(messages),
            "key_exprs": [f"{prefix}/{key}"],
            "size_limit": limit,
        }
        for i, (key, messages, _, limit) in enumerate(SIZE_CAPS)
    ]


@dataclass(frozen=True)
class Credentials:
    user: str
    password: str

    def __str__(self) -> str:  # never print a password by accident
        return f"Credentials({self.user})"

    __repr__ = __str__

    def line(self) -> str:
        return f"{self.user}:{self.password}"


class CredentialsError(ValueError):
    """Credentials that cannot be read; the message names the file or variable."""


def parse_credentials(text: str, where: str) -> Credentials:
    user, sep, password = text.strip().partition(":")
    if not sep or not user or not password:
        raise CredentialsError(f"{where}: expected one line user:password")
    return Credentials(user, password)


def new_credentials(users: list[str]) -> dict[str, Credentials]:
    """A fresh random password for each identity (192 bits, URL-safe, no ':')."""
    return {u: Credentials(u, secrets.token_urlsafe(24)) for u in users}


def open_private(path: str | Path, mode: str = "ab"):
    """Open a file for writing that only its owner may read or write (0600, whatever was
    there before and whatever the umask)."""
    flags = os.O_WRONLY | os.O_CREAT | (os.O_APPEND if "a" in mode else os.O_TRUNC)
    fd = os.open(path, flags, 0o600)
    os.fchmod(fd, 0o600)
    return os.fdopen(fd, mode)


def write_private(path: str | Path, text: str) -> None:
    """Write a file only its owner may read or write (0600, whatever was there before)."""
    with open_private(path, "w") as f:
        f.write(text)


def write_dictionary(path: Path, creds: dict[str, Credentials], more: str = "") -> None:
    """The router's dictionary file: one user:password a line (``more``: other hosts'
    routers' logins, as deploy.certs wrote them)."""
    write_private(path, "".join(c.line() + "\n" for c in creds.values()) + more)


def read_credentials(path: str | Path) -> Credentials:
    try:
        return parse_credentials(Path(path).read_text(), str(path))
    except OSError as exc:
        raise CredentialsError(f"{path}: {exc.strerror or exc}") from None


def own_credentials() -> Credentials | None:
    """This process's identity from its environment (None: no authentication)."""
    text = os.environ.get(ENV)
    return parse_credentials(text, ENV) if text else None


def rights_markdown() -> str:
    """The rules as the table in docs/protocol.md (a test keeps the two the same)."""
    lines = ["| identity | may send (ingress) | may be handed (egress) |", "|---|---|---|"]
    names = {
        "robot": "`robot-<r>`",
        WORLD: "`world`",
        SERVER: "`server`",
        LAUNCHER: "`launcher`",
        OBSERVER: "`observer`",
    }
    for role, rights in RIGHTS.items():
        cells = []
        for flow in (INGRESS, EGRESS):
            cells.append(
                "<br>".join(
                    f"{', '.join(messages)}: {', '.join(f'`{k}`' for k in keys)}"
                    for f, messages, keys in rights
                    if f == flow
                )
            )
        lines.append(f"| {names[role]} | {cells[0]} | {cells[1]} |")
    return "\n".join(lines) + "\n"
