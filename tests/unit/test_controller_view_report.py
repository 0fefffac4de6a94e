"""The status, the metrics and the events of views made from kept parts are those of views
made from scratch: the publisher's view and a whole-cell pass side by side, over random
histories of the cell, the spec and the workers' steps."""

from __future__ import annotations

import time
from typing import Any

from hypothesis import example, given, settings
from hypothesis import strategies as st
from prometheus_client import CollectorRegistry, generate_latest

from tests.unit.test_controller_cache import SERVERS, endpoint, server
from tests.unit.test_controller_view import SPECS, a_wire, assume, assume_maybe
from wired.controller.cache import CellCache
from wired.controller.publisher import StatusPublisher, View
from wired.controller.reconciler import PassReport, Step
from wired.controller.report import Reporter
from wired.controller.retries import Hold, RetryBook
from wired.controller.status import StatusBook
from wired.controller.workers import Controller
from wired.controller.workqueue import WorkQueue
from wired.model.cell import Server
from wired.model.plan import DriftKind, plan
from wired.observability.events import EventLog
from wired.observability.metrics import Metrics
from wired.opcua.actuator import CallOutcome


class Lines:
    """A logger that keeps the events it is given."""

    def __init__(self) -> None:
        self.lines: list[tuple[str, dict[str, Any]]] = []

    def info(self, name: str, **fields: Any) -> None:
        self.lines.append((name, fields))

    warning = info


class Side:
    """A reporter with its own metrics, events and status, on a clock the test moves."""

    def __init__(self, clock: list[float]) -> None:
        self.registry = CollectorRegistry()
        self.metrics = Metrics(registry=self.registry, drift_kinds=[str(k) for k in DriftKind])
        self.log = Lines()
        self.events = EventLog(log=self.log, clock=lambda: clock[0])  # type: ignore[arg-type]
        self.status = StatusBook(name="cell")
        self.reporter = Reporter(
            metrics=self.metrics, events=self.events, status=self.status, wall=lambda: clock[0]
        )

    def said(self) -> tuple[object, ...]:
        """Everything this side says: status, metrics, events (and their repeats)."""
        lines = [
            (n, {k: v for k, v in f.items() if k != "reconcile_id"}) for n, f in self.log.lines
        ]
        return (
            self.status.document(),
            [
                m
                for m in generate_latest(self.registry).decode().splitlines()
                if "_created" not in m
            ],
            lines,
            self.events.summary(),
        )


class Effector:
    async def execute(self, action: object) -> CallOutcome:
        raise AssertionError("no call is made here")


steps_ops = st.tuples(st.sampled_from(("hold", "ok", "forget")), st.integers(0, 5))
histories = st.lists(
    st.one_of(
        st.tuples(st.just("scan"), st.sampled_from(SERVERS), st.integers(0, 1), a_wire, a_wire),
        st.tuples(st.just("down"), st.sampled_from(SERVERS)),
        st.tuples(
            st.just("assume"),
            st.sampled_from(("t1", "t2")),
            st.sampled_from(("NORTH", "SOUTH")),
            st.one_of(st.none(), st.sampled_from(("p1", "p2", "p3"))),
        ),
        st.tuples(
            st.just("maybe"),
            st.sampled_from(("t1", "t2")),
            st.sampled_from(("NORTH", "SOUTH")),
            st.sampled_from(("p1", "p2", "p3")),
        ),
        st.tuples(st.just("spec"), st.integers(0, len(SPECS) - 1)),
        st.just(("refresh",)),
        steps_ops,
        st.just(("view",)),
        st.just(("view",)),
    ),
    min_size=1,
    max_size=30,
)


WIRED_T1 = ("scan", "t1", 0, ("p1", 0), None)
DOWN_WHILE_A_CALL_IS_IN_FLIGHT = [
    WIRED_T1,
    ("refresh",),
    ("view",),
    ("down", "t1"),  # its session is lost while a call of ours on it is under way
    ("assume", "t1", "SOUTH", "p2"),  # the call's Good answer lands after
    ("ok", 0),
    ("maybe", "t1", "NORTH", "p3"),  # another got no answer
    ("view",),
    ("refresh",),
    ("view",),
]
DOWN_AND_UP_WITHIN_ONE_DEBOUNCE = [
    ("view",),
    ("down", "p1"),
    ("refresh",),  # keyed in between: the snapshot has p1 down
    ("scan", "p1", 0, None, None),
    ("view",),
    ("down", "t2"),
    ("scan", "t2", 1, ("p3", 1), None),
    ("view",),
    ("refresh",),
    ("view",),
]
SCAN_FAILS_AFTER_A_CALL = [
    ("refresh",),
    ("view",),
    ("assume", "t1", "NORTH", "p1"),
    ("ok", 0),
    ("view",),
    ("down", "t1"),  # the scan the call asked for fails
    ("view",),
    ("refresh",),
    ("view",),
    ("scan", "t1", 0, ("p1", 0), None),
    ("refresh",),
    ("view",),
]


@settings(max_examples=150, deadline=None)
@given(histories)
@example(DOWN_WHILE_A_CALL_IS_IN_FLIGHT)
@example(DOWN_AND_UP_WITHIN_ONE_DEBOUNCE)
@example(SCAN_FAILS_AFTER_A_CALL)
def test_views_from_parts_say_what_views_from_scratch_say(
    history: list[tuple[object, ...]],
) -> None:
    """After every view of a random history, the publisher's status document, metrics,
    events and their repeat counts are those of a reporter given the whole cell's plan
    (each told of every server's change as the cache takes it, as ``wired run`` is)."""
    clock = [1000.0]
    cache = CellCache()
    parts, scratch = Side(clock), Side(clock)

    def server_changed(name: str, seen: Server) -> None:
        for side in (parts, scratch):
            side.reporter.server_changed(name, seen, cache.desired)

    controller = Controller(
        cache=cache,
        effector=Effector(),  # type: ignore[arg-type]
        retries=RetryBook(clock=time.monotonic),
        queue=WorkQueue(clock=time.monotonic),
        on_server=server_changed,
    )
    generation = [1]

    def viewed(view: View) -> None:
        assert cache.desired is not None
        parts.reporter.pass_done(
            view.report, cache.desired, generation=generation[0], trigger="view", working=0
        )
        report = view.report
        whole = plan(cache.desired, report.actual)
        scratch.reporter.planned(report.reconcile_id, whole)
        again = PassReport(
            reconcile_id=report.reconcile_id,
            started=report.started,
            duration=report.duration,
            discovery_duration=0.0,
            cell=cache.cell(),
            actual=report.actual,
            plan=whole,
            steps=report.steps,
            after=report.actual,
        )
        scratch.reporter.pass_done(
            again, cache.desired, generation=generation[0], trigger="view", working=0
        )

    publisher = StatusPublisher(
        cache=cache,
        controller=controller,
        on_view=viewed,
        on_plan=lambda reconcile_id, the_plan: parts.reporter.planned(reconcile_id, the_plan),
        clock=lambda: clock[0],
        wall=lambda: clock[0],
    )
    controller.set_desired(SPECS[0], generation=1)
    for name in SERVERS:
        controller.server_changed(name, server(name, 0, {}))
    for side in (parts, scratch):
        side.status.generation = 1

    def view() -> None:
        clock[0] += 1.0
        made = publisher.publish()
        assert made.report.cell == cache.cell()
        assert parts.said() == scratch.said()

    view()
    for step in history:
        match step:
            case ("scan", str(name), int(array), north, south):
                wires = {"NORTH": north, "SOUTH": south}
                controller.server_changed(name, server(name, array, wires))  # type: ignore[arg-type]
            case ("down", str(name)):
                down = Server(endpoint=endpoint(name), reachable=False, error="x")
                controller.server_changed(name, down)
            case ("assume", str(name), str(side), target):
                assume(cache, name, side, target)  # type: ignore[arg-type]
            case ("maybe", str(name), str(side), str(target)):
                assume_maybe(cache, name, side, target)
            case ("spec", int(which)):
                generation[0] += 1
                controller.set_desired(SPECS[which], generation=generation[0])
                for side_ in (parts, scratch):
                    side_.status.generation = generation[0]
            case ("refresh",):
                cache.refresh()
            case (str(kind), int(which)):
                # A worker's step on one of the calls the cell needs: held, made, or gone.
                desired = cache.desired
                assert desired is not None
                actions = plan(desired, cache.actual).actions
                if not actions:
                    continue
                action = actions[which % len(actions)]
                if kind == "hold":
                    controller.steps[action.target] = Step(
                        action, hold=Hold("BackingOff", f"retry {which}", until=clock[0] + 5)
                    )
                elif kind == "ok":
                    controller.steps[action.target] = Step(
                        action, outcome=CallOutcome(True, str(action.op), "Good")
                    )
                else:
                    controller.steps.pop(action.target, None)
            case ("view",):
                view()
    cache.refresh()
    view()
    view()


def server_events(side: Side, name: str) -> list[tuple[str, object]]:
    """The server.up and server.down lines of ``name``, with their reasons, in order."""
    return [
        (event, fields.get("reason"))
        for event, fields in side.log.lines
        if event in ("server.up", "server.down") and fields["server"] == name
    ]


def test_a_server_up_and_down_again_between_two_views_is_said_up_and_down() -> None:
    """A turntable the first view says down (not connected yet) connects, is wired, and loses
    its session before the next view: it is said up, then down (its server.down is not lost)."""
    clock = [1000.0]
    cache = CellCache()
    side = Side(clock)
    controller = Controller(
        cache=cache,
        effector=Effector(),  # type: ignore[arg-type]
        retries=RetryBook(clock=lambda: clock[0]),
        queue=WorkQueue(clock=lambda: clock[0]),
        on_server=lambda name, seen: side.reporter.server_changed(name, seen, cache.desired),
    )
    publisher = StatusPublisher(
        cache=cache,
        controller=controller,
        on_view=lambda view: side.reporter.pass_done(
            view.report, SPECS[0], generation=1, trigger="view", working=view.working
        ),
        clock=lambda: clock[0],
        wall=lambda: clock[0],
    )
    controller.on_change = publisher.poke
    controller.set_desired(SPECS[0], generation=1)
    for name in SERVERS:
        if name != "t1":
            controller.server_changed(name, server(name, 0, {}))
    publisher.publish()  # the first view: t1 not connected yet
    assert server_events(side, "t1") == [("server.down", "not connected yet")]
    clock[0] += 0.05
    controller.server_changed("t1", server("t1", 0, {}))
    controller.key_changes()
    assume(cache, "t1", "NORTH", "p1")  # its first call is made
    clock[0] += 0.05
    lost = "the link to the server was lost (network error: transport lost)"
    controller.server_changed("t1", Server(endpoint=endpoint("t1"), reachable=False, error=lost))
    clock[0] += 0.1
    publisher.publish()  # the next view, a debounce later: t1 down again
    assert server_events(side, "t1") == [
        ("server.down", "not connected yet"),
        ("server.up", None),
        ("server.down", lost),
    ]
