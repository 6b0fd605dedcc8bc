"""Newest-value-only hand-off: skipping, sequence numbers, waits, close."""

from __future__ import annotations

import threading

from uav_corridor.util.latest import Latest


def test_consumer_gets_only_the_newest_value_after_being_busy() -> None:
    latest: Latest[str] = Latest()
    updates = latest.updates(poll_s=0.05)
    latest.put("first")
    assert next(updates).value == "first"
    for i in range(10):  # the consumer is busy: ten values arrive, only the last is kept
        latest.put(f"value {i}")
    newest = next(updates)
    assert (newest.seq, newest.value) == (11, "value 9")  # seq gap 1 -> 11: nine dropped
    latest.close()
    assert list(updates) == []


def test_wait_newer_times_out_without_a_new_value() -> None:
    latest: Latest[bytes] = Latest()
    assert latest.get() is None
    seq = latest.put(b"x")
    assert latest.wait_newer(seq, 0.01) is None
    assert latest.wait_newer(seq - 1, 0.01).value == b"x"


def test_close_wakes_a_blocked_waiter() -> None:
    latest: Latest[int] = Latest()
    result: list[object] = []
    waiter = threading.Thread(target=lambda: result.append(latest.wait_newer(0, None)))
    waiter.start()
    latest.close()
    waiter.join(timeout=5)
    assert not waiter.is_alive()
    assert result == [None]
    assert latest.closed


def test_put_from_another_thread_wakes_the_consumer() -> None:
    latest: Latest[int] = Latest()
    producer = threading.Thread(target=lambda: [latest.put(i) for i in range(100)])
    producer.start()
    seen = []
    for update in latest.updates(poll_s=0.05):
        seen.append(update.value)
        if update.value == 99:
            break
    producer.join()
    assert seen == sorted(seen)
    assert seen[-1] == 99
