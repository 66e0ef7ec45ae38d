"""The public controller API of swarm-forage: everything a controller plugin imports.

A controller is a class built from one ``Setup`` and woken with ``step(observation)
-> command``. It meets ``Brain``; it may declare its own parameters (``PARAMS``, a
tuple of ``Param``) and keeps bounded state (``MEMORY_CAP_BYTES``). A server strategy
(``forage_api.server``) is a class built from one ``ServerSetup`` and asked
``decide(visit, board) -> Decision`` for every request the server accepts. The
built-in CPFA, GCFA and GCFA+ are written against this API too. docs/controllers.md
is the tutorial and the reference.
"""

from forage_api.brain import NEVER, Brain, Controller, Setup, World
from forage_api.memory import MEMORY_AFTER_TRIPS, MEMORY_CAP_BYTES, state_bytes
from forage_api.params import Param
from forage_api.server import Board, Decision, ServerSetup, ServerStrategy, Visit
from protocol.messages import Command, Observation, Point, ServerReply, ServerRequest
from protocol.scenario import Scenario

API_VERSION = "1.1"  # major.minor: a major change breaks plugins, a minor one adds to the API

__all__ = [
    "API_VERSION",
    "Board",
    "Decision",
    "MEMORY_AFTER_TRIPS",
    "MEMORY_CAP_BYTES",
    "NEVER",
    "Brain",
    "Command",
    "Controller",
    "Observation",
    "Param",
    "Point",
    "Scenario",
    "ServerReply",
    "ServerRequest",
    "ServerSetup",
    "ServerStrategy",
    "Setup",
    "Visit",
    "World",
    "state_bytes",
]
