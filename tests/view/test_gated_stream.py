"""The recorder's stream holds every log until the period's work is done (the gate is set)."""

from __future__ import annotations

import threading

from softservo.view.recorder import GatedStream


class FakeStream:
    def __init__(self) -> None:
        self.calls: list[tuple[str, tuple]] = []

    def log(self, *args):
        self.calls.append(("log", args))

    def send_columns(self, *args):
        self.calls.append(("send_columns", args))

    def set_time(self, *args):
        self.calls.append(("set_time", args))


def test_logs_wait_for_the_gate_and_the_rest_passes_through():
    fake, gate = FakeStream(), threading.Event()
    stream = GatedStream(fake, gate)
    stream.set_time("step", 3)  # not gated
    worker = threading.Thread(target=lambda: (stream.log("a", 1), stream.send_columns("b")))
    worker.start()
    worker.join(0.1)
    assert worker.is_alive() and fake.calls == [("set_time", ("step", 3))]
    gate.set()
    worker.join(5.0)
    assert not worker.is_alive()
    assert fake.calls[1:] == [("log", ("a", 1)), ("send_columns", ("b",))]
