"""The work queue keeps client-go's promises: dedup, one worker per key, backoff, delays."""

from __future__ import annotations

import asyncio
import random

from wired.controller.workqueue import QueueShutDown, WorkQueue


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def queue(clock: Clock) -> WorkQueue[str]:
    return WorkQueue(clock=clock, rng=random.Random(1), base=1.0, cap=8.0)


def test_a_key_added_twice_waits_once() -> None:
    """Adding a key that already waits does not queue it a second time."""
    q = queue(Clock())
    q.add("a")
    q.add("a")
    q.add("b")
    assert len(q) == 2
    assert [q.get_nowait(), q.get_nowait(), q.get_nowait()] == ["a", "b", None]


def test_a_key_added_while_processed_is_handed_out_again_only_after_done() -> None:
    """A key is never handed to two workers: re-added while processed, it waits for done."""
    q = queue(Clock())
    q.add("a")
    assert q.get_nowait() == "a"
    q.add("a")
    assert q.get_nowait() is None  # not to a second worker while the first holds it
    assert len(q) == 0
    q.done("a")
    assert q.get_nowait() == "a"
    q.done("a")
    assert q.idle()


def test_a_key_not_added_again_is_not_handed_out_after_done() -> None:
    """done without a new add leaves nothing behind."""
    q = queue(Clock())
    q.add("a")
    assert q.get_nowait() == "a"
    q.done("a")
    assert q.get_nowait() is None
    assert q.idle()


def test_add_after_brings_the_key_in_when_its_delay_is_over() -> None:
    """A delayed key is not handed out before its time, and is once it has come."""
    clock = Clock()
    q = queue(clock)
    q.add_after("a", 2.0)
    assert q.get_nowait() is None
    assert q.delayed() == 1
    assert len(q) == 0
    assert q.next_due() == 102.0
    clock.now = 101.9
    assert q.get_nowait() is None
    clock.now = 102.0
    assert q.get_nowait() == "a"
    assert q.delayed() == 0


def test_a_sooner_add_after_wins_over_a_later_one() -> None:
    """Of two delays for one key, the sooner counts; a later one does not push it back."""
    clock = Clock()
    q = queue(clock)
    q.add_after("a", 5.0)
    q.add_after("a", 1.0)
    q.add_after("a", 3.0)
    clock.now = 101.0
    assert q.promote() == 1
    assert q.get_nowait() == "a"
    q.done("a")
    clock.now = 106.0
    assert q.promote() == 0  # the superseded delays bring nothing in
    assert q.get_nowait() is None


def test_rate_limited_backoff_doubles_per_failure_is_capped_and_forget_resets_it() -> None:
    """Each failure of a key doubles its delay (jittered, at least half), up to the cap;
    forget starts it afresh."""
    q = queue(Clock())
    delays = [q.add_rate_limited("a") for _ in range(6)]
    for failures, delay in enumerate(delays, start=1):
        full = min(1.0 * 2 ** (failures - 1), 8.0)
        assert full / 2 <= delay <= full
    assert q.requeues("a") == 6
    q.forget("a")
    assert q.requeues("a") == 0
    assert q.add_rate_limited("a") <= 1.0


async def test_get_waits_for_an_add_and_shut_down_wakes_every_waiter() -> None:
    """A waiting get returns the key added later; shut_down ends the others."""
    q: WorkQueue[str] = WorkQueue(clock=asyncio.get_running_loop().time)
    first = asyncio.create_task(q.get())
    second = asyncio.create_task(q.get())
    await asyncio.sleep(0)
    q.add("a")
    done, _ = await asyncio.wait({first, second}, return_when=asyncio.FIRST_COMPLETED)
    assert [t.result() for t in done] == ["a"]
    q.shut_down()
    waiting = second if first in done else first
    try:
        await asyncio.wait_for(waiting, 5)
    except QueueShutDown:
        pass
    else:
        raise AssertionError("a get after shut_down returned a key")


def test_depth_counts_waiting_keys_only_and_work_is_timed() -> None:
    """len() is the keys waiting (not processed, not delayed); the processed key's age shows."""
    clock = Clock()
    q = queue(clock)
    q.add("a")
    q.add("b")
    q.add_after("c", 10)
    assert q.get_nowait() == "a"
    clock.now += 3
    assert len(q) == 1
    assert q.processing() == 1
    assert q.delayed() == 1
    assert q.longest_running() == 3.0
    assert q.unfinished_work() == 3.0
    assert not q.idle()
