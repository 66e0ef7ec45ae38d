"""The API reference of docs/controllers.md, made from the code (a test checks the two agree;
``python -m forage_api.reference docs/controllers.md`` rewrites it).

Each type's fields come from its class: name, type, default and the comment on its line.
"""

from __future__ import annotations

import inspect
import re

import forage_api as api
from forage_api import server

TYPES = (api.Setup, api.World, api.Observation, api.Command, api.ServerRequest, api.ServerReply, api.Param)
SERVER_TYPES = (server.ServerSetup, server.Visit, server.Decision)
FIELD = re.compile(r"^\s+(\w+): ([^=#]+?)(?:\s*=\s*([^#]+?))?\s*(?:#\s*(.*))?$")


def fields(cls: type) -> list[tuple[str, str, str, str]]:
    """(name, type, default, comment) of each annotated field, in the order of the source."""
    out = []
    for line in inspect.getsource(cls).splitlines()[1:]:
        m = FIELD.match(line)
        if m and not line.lstrip().startswith(("def ", "@", "#")):
            name, kind, default, comment = m.groups()
            out.append((name, kind.strip(), (default or "").strip(), (comment or "").strip()))
    return out


def _table(cls: type) -> str:
    doc = (inspect.getdoc(cls) or "").split("\n\n")[0].replace("\n", " ")
    rows = [f"### `{cls.__name__}`", "", doc, "", "| field | type | default | meaning |", "|---|---|---|---|"]
    for name, kind, default, comment in fields(cls):
        shown = f"`{default}`" if default else "required"
        rows.append(f"| `{name}` | `{_cell(kind)}` | {shown} | {_cell(comment)} |")
    return "\n".join(rows)


def markdown() -> str:
    """The reference section: constants, the Brain protocol and every type's fields."""
    brain = [
        "### `Brain`",
        "",
        "What the robot process and the in-process engine need of a controller object:",
        "",
        "| member | meaning |",
        "|---|---|",
        "| `__init__(setup: Setup)` | built once per robot life (a restart builds a new one with `boot_id` 1) |",
        f"| `step(obs: Observation) -> Command` | {_first_line(api.Brain.step)} |",
        "| `trip: int` | optional: its newest request's trip, for telemetry (the dashboard's trips column) |",
        "| `queue_fill: int` | optional: positions it holds for upload, for telemetry (0 if it has none) |",
        "| `PARAMS: tuple[Param, ...]` | optional, on the class: its own parameters (`plugin.<name>`) |",
    ]
    base = [
        "### `Controller`",
        "",
        (inspect.getdoc(api.Controller) or "").replace("\n", " "),
        "",
        "| member | meaning |",
        "|---|---|",
        "| `robot_id`, `boot_id`, `rng`, `params`, `world` | the setup's, kept |",
        "| `trip: int` | its requests' trips so far (`request` counts them) |",
        "| `queue_fill` | 0 unless a subclass says otherwise |",
        *(_method_row(getattr(api.Controller, name)) for name in ("request", "clamp")),
    ]
    constants = [
        "### Constants",
        "",
        "| name | value | meaning |",
        "|---|---|---|",
        f"| `API_VERSION` | `{api.API_VERSION!r}` | major.minor: a major change breaks plugins, a minor one adds |",
        f"| `NEVER` | `2**{api.NEVER.bit_length() - 1}` | a `wake_tick` that never comes: wake me only on an event |",
        f"| `MEMORY_CAP_BYTES` | `{api.MEMORY_CAP_BYTES:_}` | the most `state_bytes(brain)` may be |",
        f"| `MEMORY_AFTER_TRIPS` | `{api.MEMORY_AFTER_TRIPS}` | ... once the swarm has made this many trips in all |",
    ]
    parts = ["\n".join(constants), "\n".join(brain), "\n".join(base), *(_table(t) for t in TYPES)]
    return "\n\n".join(parts) + "\n"


def server_markdown() -> str:
    """The server strategies' reference section: the strategy, the board and their types."""
    board = [
        "### `Board`",
        "",
        (inspect.getdoc(server.Board) or "").replace("\n", " "),
        "",
        "| member | meaning |",
        "|---|---|",
        *(f"| `{name}: {kind}` | {_cell(comment)} |" for name, kind, _, comment in fields(server.Board)),
        *(_method_row(getattr(server.Board, name)) for name in BOARD_METHODS),
    ]
    strategy = [
        "### `ServerStrategy`",
        "",
        "What the server process and the in-process engine need of a strategy object:",
        "",
        "| member | meaning |",
        "|---|---|",
        "| `__init__(setup: ServerSetup)` | built once per server process (a restarted server builds a new one) |",
        f"| `decide(visit: Visit, board: Board) -> Decision` | {_first_line(server.ServerStrategy.decide)} |",
        "| `save() -> value` | optional: its own state, as JSON values, stored with every commit |",
        "| `load(value)` | optional (with `save`): a restarted server's state from the store; `None`: none stored |",
        "| `PARAMS: tuple[Param, ...]` | optional, on the class: its own parameters (`strategy.<name>`) |",
    ]
    return "\n\n".join(["\n".join(strategy), "\n".join(board), *(_table(t) for t in SERVER_TYPES)]) + "\n"


BOARD_METHODS = ("cell_of", "centre_of", "reserve", "least_visited_block", "lay", "choose_waypoint")


def _method_row(fn) -> str:
    return f"| `{_cell(fn.__name__ + _signature(fn))}` | {_cell(_summary(fn))} |"


def _summary(fn) -> str:
    return (inspect.getdoc(fn) or "").split("\n\n")[0].replace("\n", " ")


def _signature(fn) -> str:
    return str(inspect.signature(fn)).replace("(self, ", "(").replace("(self)", "()").replace("'", "")


def _cell(text: str) -> str:
    return text.replace("|", "\\|")  # a bar inside a table cell, even in code, ends the cell


def _first_line(fn) -> str:
    return (inspect.getdoc(fn) or "").splitlines()[0]


def write(path: str) -> None:
    """Rewrite the two reference sections of docs/controllers.md from the code."""
    with open(path, encoding="utf-8") as f:
        text = f.read()
    for marker, body in (("reference", markdown()), ("server reference", server_markdown())):
        begin, end = f"<!-- {marker}: begin -->", f"<!-- {marker}: end -->"
        a, b = text.index(begin) + len(begin), text.index(end)
        text = text[:a] + "\n\n" + body + "\n" + text[b:]
    with open(path, "w", encoding="utf-8") as f:
        f.write(text)


if __name__ == "__main__":  # python -m forage_api.reference docs/controllers.md
    import sys

    write(sys.argv[1])
