"""Where decisions go: MCAP (via record), Foxglove WebSocket, UDP for PlotJuggler, JSON lines, status."""

from capskin.outputs.base import Fanout, RecorderSink, Sink

__all__ = ["Fanout", "RecorderSink", "Sink"]
