"""What a node's state machine asks its shell to do: the machines stay free of I/O.

A machine takes decoded events and returns these; the node's Zenoh shell carries
them out (put on a key, answer a query) and owns nothing but sessions and time.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Publish:
    """Put ``payload`` on ``key``."""

    key: str
    payload: bytes


@dataclass(frozen=True)
class Query:
    """Ask the queryable on ``key`` with ``payload``; its replies come back as events."""

    key: str
    payload: bytes


@dataclass(frozen=True)
class Reply:
    """Answer the query ``to`` (the shell's handle of it) with ``payload``."""

    to: Any
    payload: bytes


@dataclass(frozen=True)
class ReplyError:
    """Refuse the query ``to``, saying why."""

    to: Any
    text: str


Action = Publish | Query | Reply | ReplyError
