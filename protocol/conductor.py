"""The lockstep tick, written once: a pure state machine that both harnesses run.

One door, after Dask's worker state machine (distributed/worker_state_machine.py,
``handle_stimulus`` returning instructions): an executor hands the conductor an event
and carries out the instructions it gets back, in order, each of which ends in the next
event. The in-process engine (experiments.engine) carries them out by direct calls; the
world node (world.node) over Zenoh, holding its clock where a fault must land. What is
decided here is all of the tick's order, the outage's and the crashes' timing and the
time limit; docs/architecture.md draws it.

A tick t:

* ``TickBegins(t)``: the outage begins (``ServerDown``) or ends (``ServerUp``) at the start
  of its first tick and of the first tick after it; then ``Wake``: the robots the world's
  step woke are woken and answer. (``Wake``, ``Serve``, ``Step`` and ``Finish`` are of the
  tick at hand: one instance each, so that a tick without faults makes few objects.)
* ``Answered(t, robots, failed)``: ``Fail(t, robot)`` for each robot whose brain failed
  (the failure policy: its body stops for good), ``Apply(t, robots)``, each answer to its
  body in robot-id order (and its request on its way to the server), then ``Serve``:
  the tick's end, at which the server handles the requests that reached it.
* ``Served(t, done)``: the fault plan's ``Crash`` and ``Restart`` at the end of their
  ticks, then ``Finish`` once every resource is home, the time limit is reached or a
  brain has failed (unless ``faults.brain_fault = "go-on"``), else ``Step``: the world
  steps to t + 1, whose ``TickBegins`` follows.
"""

from __future__ import annotations

from typing import NamedTuple

from protocol.exchange import FaultSchedule
from protocol.scenario import Scenario

# -- events: what an executor tells the conductor ------------------------------------


class TickBegins(NamedTuple):
    tick: int


class Answered(NamedTuple):
    tick: int
    robots: tuple[int, ...]  # those whose answers came (in lockstep, in time) and the judge took
    failed: tuple[int, ...] = ()  # those whose brains failed (protocol.judge.BrainFault)


class Served(NamedTuple):
    tick: int
    done: bool  # every resource is home


# -- instructions: what the conductor tells an executor to do ------------------------


class ServerDown(NamedTuple):
    tick: int


class ServerUp(NamedTuple):
    tick: int


class Wake(NamedTuple):
    pass  # of the tick at hand (the executor's): one instance, made once


class Apply(NamedTuple):
    tick: int
    robots: tuple[int, ...]  # in robot-id order


class Fail(NamedTuple):
    tick: int
    robot: int  # its brain failed: its body stops for good


class Serve(NamedTuple):
    pass  # of the tick at hand (the executor's): one instance, made once


class Crash(NamedTuple):
    tick: int
    robots: tuple[int, ...]


class Restart(NamedTuple):
    tick: int
    robots: tuple[int, ...]


class Step(NamedTuple):
    pass  # of the tick at hand (the executor's): one instance, made once


class Finish(NamedTuple):
    pass  # of the tick at hand (the executor's): one instance, made once


WAKE, SERVE, STEP, FINISH = Wake(), Serve(), Step(), Finish()  # the common tick allocates none of them

Event = TickBegins | Answered | Served
Instruction = ServerDown | ServerUp | Wake | Fail | Apply | Serve | Crash | Restart | Step | Finish
# every executor carries out each of them
INSTRUCTIONS = (ServerDown, ServerUp, Wake, Fail, Apply, Serve, Crash, Restart, Step, Finish)


class Conductor:
    """The tick's rules for one scenario: its fault plan in ticks and its time limit."""

    def __init__(self, scenario: Scenario):
        self.schedule = FaultSchedule.of(scenario)
        self.max_ticks = round(scenario.time_limit_s / scenario.params.world.tick_s)
        self.finished = False
        self.failed: set[int] = set()  # robots whose brains failed
        self.stop_on_fault = scenario.params.faults.brain_fault == "stop"
        self._handlers = {TickBegins: self._begins, Answered: self._answered, Served: self._served}  # one an event
        s = self.schedule
        self._fault_ticks = {t for t in (s.down_from, s.down_until, s.crash_tick, s.restart_tick) if t is not None}

    def handle(self, event: Event) -> list[Instruction]:
        """The instructions an event gives, in the order they are to be carried out."""
        return self._handlers[type(event)](event)

    def _answered(self, event: Answered) -> list[Instruction]:
        tick, robots, failed = event
        apply = Apply(tick, tuple(sorted(robots)) if robots else ())
        if not failed:  # the common tick
            return [apply, SERVE]
        self.failed.update(failed)
        return [*(Fail(tick, rid) for rid in sorted(failed)), apply, SERVE]

    def _begins(self, event: TickBegins) -> list[Instruction]:
        (tick,) = event
        if tick not in self._fault_ticks:  # the common tick: nothing of the fault plan
            return [WAKE]
        s, out = self.schedule, []
        if tick == s.down_from:
            out.append(ServerDown(tick))
        if tick == s.down_until:
            out.append(ServerUp(tick))
        return [*out, WAKE]

    def ends(self, tick: int, done: bool) -> bool:
        """Whether the run ends with ``tick``: every resource home, the time limit, or a
        failed brain (the failure policy: unless the swarm goes on without it). The paced
        clock asks this too, at each of its ticks."""
        self.finished = done or tick >= self.max_ticks or (self.stop_on_fault and bool(self.failed))
        return self.finished

    def fail(self, robots) -> None:
        """Brains the paced clock heard fail (the lockstep tick names them in ``Answered``)."""
        self.failed.update(robots)

    def _served(self, event: Served) -> list[Instruction]:
        tick, done = event
        end = FINISH if self.ends(tick, done) else STEP
        if tick not in self._fault_ticks:
            return [end]
        s, out = self.schedule, []
        if tick == s.crash_tick:
            out.append(Crash(tick, s.crashed))
        if tick == s.restart_tick:
            out.append(Restart(tick, s.crashed))
        return [*out, end]

    def lost_to_outage(self, arrival_tick: int) -> bool:
        """The outage rule: a request reaching the server at ``arrival_tick`` while it is
        down is swallowed (its robot hears nothing)."""
        return self.schedule.server_down(arrival_tick)
