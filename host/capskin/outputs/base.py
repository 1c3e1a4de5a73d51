"""The one interface every output implements, and the fan-out the daemon writes to.

Messages are addressed by topic (`capskin.record.schemas`): device topics carry CBOR payload bytes,
the others JSON-able dicts with a top-level `timestamp` in float seconds. A sender that has the
dict's JSON text already (json.dumps(msg, separators=(",", ":"), allow_nan=False), made from the
same values) passes it as `text`; a sink with `send_text` (the recorder, JSON lines) writes it
instead of encoding the dict again, the others get the dict. An output that fails is
logged and counted, never allowed to stop the daemon or the recording.
"""

from __future__ import annotations

import logging
from typing import Any, Protocol

from capskin.record.mcap_writer import Recorder

log = logging.getLogger(__name__)


class Sink(Protocol):
    def send(
        self, topic: str, msg: dict[str, Any] | bytes, log_time_ns: int, publish_time_ns: int
    ) -> None: ...

    def close(self) -> None: ...


class RecorderSink:
    """Everything to the MCAP file: device bytes as CBOR, the rest as JSON."""

    def __init__(self, recorder: Recorder) -> None:
        self.recorder = recorder

    def send(self, topic: str, msg: dict[str, Any] | bytes, log_time_ns: int, publish_time_ns: int) -> None:
        if isinstance(msg, bytes):
            self.recorder.write_bytes(topic, msg, log_time_ns, publish_time_ns)
        else:
            self.recorder.write_json(topic, msg, log_time_ns)

    def send_text(self, topic: str, text: str, log_time_ns: int, publish_time_ns: int) -> None:
        """A JSON message as its text: the bytes write_json writes for the dict."""
        self.recorder.write_bytes(topic, text.encode(), log_time_ns)

    def metadata(self, name: str, data: dict[str, str]) -> None:
        self.recorder.metadata(name, data)

    def keep(self, topic: str, data: bytes, log_time_ns: int) -> None:
        self.recorder.keep(topic, data, log_time_ns)

    def close(self) -> None:
        self.recorder.close()


class Fanout:
    """Sends each message to every sink; a sink that raises is counted and the others still get it."""

    def __init__(self, sinks: list[Any] | None = None) -> None:
        self.sinks: list[Any] = list(sinks or [])
        self.errors: dict[str, int] = {}
        self._routes_of: list[Any] | None = None
        self._routes: list[tuple[Any, Any, bool]] = []
        self._wants_text = False
        self._enders: list[Any] = []  # the sinks with `ended`

    def add(self, sink: Any) -> None:
        self.sinks.append(sink)

    def _sink_routes(self) -> list[tuple[Any, Any, bool]]:
        """Per sink (sink, its send_text or None, is it the recorder), looked up once per list of
        sinks instead of once per message (three messages a frame), with what `wants_text` and
        `ended` ask of them."""
        if self._routes_of != self.sinks:
            self._routes = [
                (sink, getattr(sink, "send_text", None), isinstance(sink, RecorderSink))
                for sink in self.sinks
            ]
            self._wants_text = any(send_text is not None for _, send_text, _ in self._routes)
            self._enders = [sink for sink in self.sinks if hasattr(sink, "ended")]
            self._routes_of = list(self.sinks)
        return self._routes

    @property
    def wants_text(self) -> bool:
        """Some sink writes JSON text (`send_text`): worth making a message's text with it."""
        self._sink_routes()
        return self._wants_text

    @property
    def ended(self) -> bool:
        """An output that ends the run has ended (stdout's reader closed the pipe)."""
        self._sink_routes()
        return any(sink.ended for sink in self._enders) if self._enders else False

    def send(
        self,
        topic: str,
        msg: dict[str, Any] | bytes,
        log_time_ns: int,
        publish_time_ns: int | None = None,
        record: bool = True,
        text: str | None = None,
    ):
        """`record=False`: the live outputs only (not the recording), e.g. "unknown" records;
        `text`: the dict's JSON text, for the sinks that write JSON text (`send_text`)."""
        pub = log_time_ns if publish_time_ns is None else publish_time_ns
        for sink, send_text, recorder in self._sink_routes():
            if not record and recorder:
                continue
            try:
                if text is not None and send_text is not None:
                    send_text(topic, text, log_time_ns, pub)
                else:
                    sink.send(topic, msg, log_time_ns, pub)
            except Exception as exc:  # an output must never take the daemon down
                name = type(sink).__name__
                self.errors[name] = self.errors.get(name, 0) + 1
                if self.errors[name] == 1 or self.errors[name] % 1000 == 0:
                    log.warning("output %s failed (%d times): %s", name, self.errors[name], exc)

    def send_kept(self, topic: str, data: bytes, log_time_ns: int) -> None:
        """Like send; a recorder also repeats it in each rotated part (the hello a part needs)."""
        for sink in self.sinks:
            try:
                if hasattr(sink, "keep"):
                    sink.keep(topic, data, log_time_ns)
                else:
                    sink.send(topic, data, log_time_ns, log_time_ns)
            except Exception as exc:
                log.warning("output %s failed: %s", type(sink).__name__, exc)

    def metadata(self, name: str, data: dict[str, str]) -> None:
        for sink in self.sinks:
            if hasattr(sink, "metadata"):
                sink.metadata(name, data)

    def close(self) -> None:
        for sink in self.sinks:
            try:
                sink.close()
            except Exception as exc:
                log.warning("closing %s failed: %s", type(sink).__name__, exc)
