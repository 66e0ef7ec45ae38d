"""The judge of a brain's answer: one function of the shared rules, run by every harness.

``Judge.ask`` steps a brain on an observation and returns its command, checked; a brain
that raises, uses its CPU budget without answering (``robot.step_cpu_s``), holds more
than its memory cap (``robot.brain_memory_mib``, measured every ``MEMORY_EVERY``th
answer), answers something that is not a ``Command``, or answers one the rules refuse
is a ``BrainFault`` naming the robot, its boot, the tick, the kind of fault and the
cause in one line. The rules are the wire's (each field by the codec's schema of a ``cmd`` and
a ``request``), and what the world and the server would refuse anyway: a target outside
the arena, a wake tick that is not after the tick answered, a request in another
robot's or another boot's name. docs/controllers.md lists every field's valid values.
"""

from __future__ import annotations

from typing import Any

from protocol import codec
from protocol.messages import Command, Observation, ServerRequest
from protocol.scenario import Scenario
from protocol.state_size import state_bytes
from protocol.step_watch import StepTimeout, StepWatch

# kinds of fault, beside the codec's reasons for a field (wrong-type, out-of-range, ...)
RAISED = "raised"  # step() raised
NO_ANSWER = "no-answer"  # step() used its CPU budget and had not returned
OVER_MEMORY = "over-memory"  # the brain held more than its cap (or its process ran out)
NOT_A_COMMAND = "not-a-command"
OUT_OF_ARENA = "out-of-arena"
PAST_WAKE = "past-wake"
IMPOSTOR = "impostor"
RESERVED_STATE = "reserved-state"
# the state of the answer a robot process sends for a brain that failed (its body stops
# for good, at that tick, in every harness); states beginning with "!" are the harness's
FAILED_STATE = "!failed"
FAILED = Command(target=None, wake_tick=2**62, state=FAILED_STATE, stop=True)
# the bounds of the wire's checks (codec.SCHEMAS["cmd"]) that the fast path of Judge.ask
# repeats: tests/test_judge.py holds the two to one verdict
TICK_MAX, TOLERANCE_MAX, STATE_MAX = 2**62, 100.0, 32
# the wire's checks of the fields a brain fills in (the harness stamps the others)
CMD_FIELDS = tuple(
    (name, Command._fields.index(name), check) for name, check in codec.SCHEMAS["cmd"] if name in Command._fields
)


# a robot's answers between two measures of its brain's state: the same answers, and so
# the same ticks, in every harness (a measure of a GCFA brain, ~7 kB, takes ~80 us: one
# every 256 answers costs under 1 % of a trial)
MEMORY_EVERY = 256


class BrainFault(Exception):
    """A brain's failure at a tick: what the record keeps, and its one line."""

    def __init__(self, robot_id: int, boot_id: int, tick: int, kind: str, cause: str):
        super().__init__(f"robot {robot_id}'s brain failed at tick {tick}: {kind}: {cause}")
        self.robot_id, self.boot_id, self.tick, self.kind, self.cause = robot_id, boot_id, tick, kind, cause

    def as_row(self) -> dict[str, Any]:
        return {"robot": self.robot_id, "boot": self.boot_id, "tick": self.tick, "kind": self.kind, "cause": self.cause}


class Judge:
    """The judge of one boot of one robot: its brain's answers checked, each step timed,
    its state measured."""

    __slots__ = ("boot_id", "half", "near", "watch", "cap_bytes", "answers", "trips")

    def __init__(self, scenario: Scenario, boot_id: int):
        robot = scenario.params.robot
        self.boot_id, self.half = boot_id, scenario.reach_m
        self.near = min(self.half, codec.MAX_COORD)  # a target the fast path takes lies within
        self.watch = StepWatch(robot.step_cpu_s)
        self.cap_bytes = robot.brain_memory_mib * 2**20
        self.answers = 0
        self.trips = 0  # the requests it numbered (a request with trip None)

    def ask(self, brain, obs: Observation) -> Command:
        """The brain's answer to ``obs``, judged (see ``judge``)."""
        try:
            with self.watch:
                cmd = brain.step(obs)
        except StepTimeout:
            cause = f"step() used {self.watch.budget_s:g} s of CPU without answering (robot.step_cpu_s)"
            raise _fault(obs, self.boot_id, NO_ANSWER, cause) from None
        except BrainFault:
            raise  # a brain that wraps another's (forage check-controller's probe)
        except MemoryError:  # a robot process's cap (RLIMIT_DATA), reached inside the step
            raise _fault(obs, self.boot_id, OVER_MEMORY, "MemoryError: its process's memory cap") from None
        except Exception as exc:  # the brain's fault, whatever it is: said in one line
            raise _fault(obs, self.boot_id, RAISED, _last_line(exc)) from exc
        self.answers += 1
        if self.answers % MEMORY_EVERY == 0 and (held := state_bytes(brain)) > self.cap_bytes:
            cap = f"{self.cap_bytes / 2**20:g} MiB"
            cause = f"its state holds {held / 2**20:.1f} MiB, over its cap of {cap} (robot.brain_memory_mib)"
            raise _fault(obs, self.boot_id, OVER_MEMORY, cause)
        # the common answer, first: exact types within their bounds, no request; it is one
        # ``judge`` takes, so it is taken. Anything else is judged field by field, which
        # takes it too or says what is wrong (a brain answers ~200,000 times a wall second)
        if type(cmd) is Command:
            target, wake, tol, sense, state, request, stop = cmd
            near = self.near
            if (
                request is None
                and type(wake) is int
                and obs.tick < wake <= TICK_MAX
                and type(tol) is float
                and 0.0 <= tol <= TOLERANCE_MAX
                and (sense is True or sense is False)
                and (stop is True or stop is False)
                and type(state) is str
                and len(state) <= STATE_MAX
                and not state.startswith("!")
                and (
                    target is None
                    or type(target) is tuple
                    and len(target) == 2
                    and type(target[0]) is float
                    and type(target[1]) is float
                    and -near <= target[0] <= near
                    and -near <= target[1] <= near
                )
            ):
                return cmd
        if type(cmd) is Command and type(cmd.request) is ServerRequest and None in cmd.request[:3]:
            cmd = cmd._replace(request=self._filled(cmd.request, obs))
        return judge(cmd, obs, self.boot_id, self.half)

    def _filled(self, req: ServerRequest, obs: Observation) -> ServerRequest:
        """A request with the robot's identity where it left it out, and a trip numbered
        one more than the last one the harness numbered where it gave none."""
        robot_id = obs.robot_id if req.robot_id is None else req.robot_id
        boot_id = self.boot_id if req.boot_id is None else req.boot_id
        if req.trip is None:
            self.trips += 1
        return req._replace(robot_id=robot_id, boot_id=boot_id, trip=self.trips if req.trip is None else req.trip)


def judge(cmd: Any, obs: Observation, boot_id: int, half: float) -> Command:
    """``cmd`` if the rules take it as the answer of robot ``obs.robot_id`` (of boot
    ``boot_id``) to the wake of ``obs.tick`` in an arena of half-side ``half``; otherwise
    the BrainFault that says why."""
    if not isinstance(cmd, Command):
        raise _fault(obs, boot_id, NOT_A_COMMAND, f"step returned {type(cmd).__name__}, not a Command")
    try:
        for name, at, check in CMD_FIELDS:
            check(name, cmd[at])
    except codec.ProtocolError as exc:
        raise _fault(obs, boot_id, exc.reason, str(exc).split(": ", 1)[-1]) from None
    target = cmd.target
    if target is not None and not (-half <= target[0] <= half and -half <= target[1] <= half):
        cause = f"target ({target[0]:g}, {target[1]:g}) outside the arena (±{half:g} m)"
        raise _fault(obs, boot_id, OUT_OF_ARENA, cause)
    if cmd.state.startswith("!"):
        raise _fault(
            obs, boot_id, RESERVED_STATE, f"state {cmd.state[:32]!r}: states beginning with '!' are the harness's"
        )
    if cmd.wake_tick <= obs.tick:
        cause = f"wake_tick {cmd.wake_tick} is not after the tick answered, {obs.tick}"
        raise _fault(obs, boot_id, PAST_WAKE, cause)
    if cmd.request is not None:
        _judge_request(cmd.request, obs, boot_id)
    return cmd


def _fault(obs: Observation, boot_id: int, kind: str, cause: str) -> BrainFault:
    return BrainFault(obs.robot_id, boot_id, obs.tick, kind, cause)


def _judge_request(req: Any, obs: Observation, boot_id: int) -> None:
    if not isinstance(req, ServerRequest):
        raise _fault(obs, boot_id, NOT_A_COMMAND, f"Command.request is a {type(req).__name__}, not a ServerRequest")
    try:
        codec.check_fields("request", {**req._asdict(), "tick": obs.tick})
    except codec.ProtocolError as exc:
        raise _fault(obs, boot_id, exc.reason, "request " + str(exc).split(": ", 1)[-1]) from None
    if (req.robot_id, req.boot_id) != (obs.robot_id, boot_id):
        raise _fault(
            obs, boot_id, IMPOSTOR, f"a request as robot {req.robot_id} boot {req.boot_id}, not as its own setup's"
        )


def _last_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[-1]}" if text else type(exc).__name__
