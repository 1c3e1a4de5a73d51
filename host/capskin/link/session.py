"""One board's session: open, handshake (hello, version check), set_params, frames, reconnect.

Non-blocking: the daemon calls `poll()` for every board in one loop, so several boards share a
thread and a recording. Damaged frames are counted (CRC/COBS/oversize) and skipped; undecodable
messages are counted and skipped; sequence gaps are counted and reported as link events; a lost
link is reopened every `reconnect_s`, and the gap is marked when frames resume. Each board's frames
are an isolation boundary (`isolation.Faults`): whatever one message raises is counted by kind and
the loop goes on. A hello whose constants the host cannot convert with (0 nH, a 0 period, a
debounce beyond the board's own range) refuses the board by name. After a new hello the sequence
restarts, so the frames lost over a restart are estimated from the time, not from seq numbers.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from capskin.config import BoardConfig
from capskin.config.schema import PARAM_RANGES
from capskin.isolation import Faults, safe_text
from capskin.link.diagnose import SEEN_MAX, another_version, no_hello
from capskin.link.status import BoardStatus
from capskin.link.transport import LinkLost, open_transport
from capskin.protocol import (
    Ack,
    Hello,
    Nack,
    Param,
    ProtocolError,
    ReferenceUpdate,
    RequestHello,
    Sample,
    SetParams,
    VersionError,
    decode,
    encode_frame,
    enum_name,
)
from capskin.protocol.batch import BatchDecoder, SampleBlock
from capskin.protocol.keys import PROTOCOL_MAJOR, SEQ_WRAP, TANK

log = logging.getLogger(__name__)
SILENCE_S = 2.0  # no frame for this long while live: the link is treated as lost
# What a board's hello may say of a channel: the tank table's ranges (protocol/keys.toml [tank], the
# firmware's board-file ranges; f_ref_hz its clock range over the largest divider). Outside them pF
# are not computable.
HELLO_CHANNEL_RANGES: dict[str, tuple[int, int]] = {name: (t.low, t.high) for name, t in TANK.items()}


@dataclass(frozen=True)
class DeviceMessage:
    """One intact device message as received: the payload is what gets recorded, byte-exact."""

    board: str
    payload: bytes
    msg: Any
    arrival_ns: int


@dataclass(frozen=True)
class LinkEvent:
    board: str
    event: str  # connected | disconnected | gap | error
    detail: str
    arrival_ns: int
    lost: int = 0


@dataclass
class _Pending:
    name: str
    sent_ns: int


class HandshakeError(RuntimeError):
    """The board answered but cannot be used (wrong protocol, missing channels)."""


@dataclass
class BoardSession:
    cfg: BoardConfig
    on_message: Callable[[DeviceMessage], None]
    on_event: Callable[[LinkEvent], None]
    opener: Callable[[str, int], Any] = open_transport
    clock_ns: Callable[[], int] = time.time_ns
    state: str = "closed"  # closed | handshake | live | failed
    hello: Hello | None = None
    status: BoardStatus = field(init=False)

    def __post_init__(self) -> None:
        self.status = BoardStatus(self.cfg.name)
        self.transport: Any = None
        self.deframer = BatchDecoder(reuse=True)  # blocks handed on within poll()
        self._cmd_seq = 0
        self._pending: dict[int, _Pending] = {}
        self._last_seq: int | None = None
        self._last_sample_ns: int | None = None  # arrival of the last sample (a restart's gap estimate)
        self._seq_restarted = False  # a hello came: the next sample's seq starts a new count
        self.faults = Faults(self.cfg.name)
        self._gap_reason = ""  # set when a live link was lost: the next frame marks the gap
        self._warned = False
        self._next_try_ns = 0
        self._deadline_ns = 0
        self._last_rx_ns = 0
        self._crc_base = 0
        self._seen = bytearray()  # this handshake attempt's bytes: why no hello came (link.diagnose)
        self._seen_frames = 0
        self._said = ""  # the last diagnosis logged at warning level (not repeated every retry)

    # -- connection -------------------------------------------------------------------------
    def _try_open(self, now_ns: int) -> None:
        self._next_try_ns = now_ns + int(self.cfg.reconnect_s * 1e9)
        try:
            self.transport = self.opener(self.cfg.port, self.cfg.baudrate)
        except LinkLost as exc:
            if not self._warned:
                self._warned = True
                log.warning("%s: %s (retrying every %.1f s)", self.cfg.name, exc, self.cfg.reconnect_s)
            return
        self._crc_base += self.deframer.stats.damaged
        self.deframer = BatchDecoder(reuse=True)  # blocks handed on within poll()
        self.state = "handshake"
        self.hello = None
        self._seen.clear()
        self._seen_frames = 0
        self._deadline_ns = now_ns + int(self.cfg.handshake_timeout_s * 1e9)
        self._last_rx_ns = now_ns
        self.send(RequestHello, "request_hello")

    def _lost(self, reason: str, now_ns: int) -> None:
        if self.transport is not None:
            self.transport.close()
            self.transport = None
        was_live = self.state == "live"
        self.state = "closed"
        self.status.connected = False
        self._next_try_ns = now_ns + int(self.cfg.reconnect_s * 1e9)
        if was_live:
            log.warning("%s: link lost: %s", self.cfg.name, reason)
            self.on_event(LinkEvent(self.cfg.name, "disconnected", reason, now_ns))
            self._gap_reason = "reconnect"
            self._warned = False

    def close(self) -> None:
        if self.transport is not None:
            self.transport.close()
            self.transport = None
        self.state = "closed"
        self.status.connected = False

    def fileno(self) -> int | None:
        """The open link's descriptor to wait on; None when the transport has none (it must be polled).
        Without a link (closed, waiting to reconnect) there is nothing to wait on but time: -1."""
        if self.transport is None:
            return -1
        get = getattr(self.transport, "fileno", None)
        return None if get is None else get()

    # -- commands -----------------------------------------------------------------------------
    def send(self, cls: type, name: str, **fields: Any) -> int | None:
        """Send a command (a protocol dataclass taking `seq`); returns its seq, None if the link is down."""
        if self.transport is None:
            return None
        seq = self._cmd_seq
        self._cmd_seq = (self._cmd_seq + 1) % SEQ_WRAP
        try:
            self.transport.write(encode_frame(cls(seq=seq, **fields)))
        except LinkLost as exc:
            self._lost(str(exc), self.clock_ns())
            return None
        self._pending[seq] = _Pending(name, self.clock_ns())
        return seq

    # -- the loop -------------------------------------------------------------------------------
    def poll(self) -> int:
        """Read and handle whatever arrived; returns the number of messages handled."""
        now = self.clock_ns()
        if self.state in ("closed",):
            if now >= self._next_try_ns:
                self._try_open(now)
            if self.transport is None:
                return 0
        try:
            data = self.transport.read_available()
        except LinkLost as exc:
            self._lost(str(exc), now)
            return 0
        n = 0
        if data:
            self._last_rx_ns = now
            if self.state == "handshake":
                self._seen += data[: max(0, SEEN_MAX - len(self._seen))]
            for item in self.deframer.feed(data):
                if type(item) is SampleBlock:  # decoded and checked in the batch: no codec.decode
                    for i in range(len(item)):
                        self._seen_frames += self.state == "handshake"
                        payload, sample = item.frame(i)
                        self._isolated(sample, payload, now)
                    n += len(item)
                    continue
                self._seen_frames += self.state == "handshake"
                self._handle(item.payload, now)
                n += 1
            self.status.crc_errors = self._crc_base + self.deframer.stats.damaged
        if self.state == "handshake" and now > self._deadline_ns:
            self._explain_no_hello()
            self._lost(f"no hello within {self.cfg.handshake_timeout_s} s", now)
        elif self.state == "live" and now - self._last_rx_ns > SILENCE_S * 1e9:
            self._lost(f"silent for {SILENCE_S} s", now)
        return n

    def _handle(self, payload: bytes, now_ns: int) -> None:
        try:
            msg = decode(payload)
        except VersionError as exc:
            self.status.bad_messages += 1
            if self.state != "handshake":  # one message of another version mid-run: counted, no flood
                self.faults.add("other protocol version", safe_text(exc))
                return
            self.state = "failed"
            self.status.reason = "another protocol version"
            self.on_event(LinkEvent(self.cfg.name, "error", str(exc), now_ns))
            log.error("%s: %s", self.cfg.name, another_version(str(exc), self.cfg.port))
            return
        except ProtocolError as exc:
            self.status.bad_messages += 1
            self.faults.add("bad message", safe_text(exc))
            return
        self._isolated(msg, payload, now_ns)

    def _isolated(self, msg: Any, payload: bytes, now_ns: int) -> None:
        try:
            self._dispatch(msg, payload, now_ns)
        except Exception as exc:  # noqa: BLE001 - the isolation boundary of this board's frames
            self.status.bad_messages += 1
            self.faults.add(f"{type(msg).__name__.lower()} not handled", safe_text(exc))

    def _dispatch(self, msg: Any, payload: bytes, now_ns: int) -> None:
        if isinstance(msg, Hello):
            self._on_hello(msg, payload, now_ns)
            return
        if self.state != "live":
            return  # frames before the hello cannot be converted (no channel constants yet)
        if isinstance(msg, Sample):
            self._check_seq(msg.seq, now_ns)
            self._last_sample_ns = now_ns
            self.status.frames += 1
        elif isinstance(msg, ReferenceUpdate):
            self.status.reference_updates += 1
        elif isinstance(msg, (Ack, Nack)):
            pending = self._pending.pop(msg.seq, None)
            what = pending.name if pending else f"command {msg.seq}"
            if isinstance(msg, Nack):
                log.warning("%s: %s refused: code %d %s", self.cfg.name, what, msg.code, msg.detail or "")
        dm = object.__new__(DeviceMessage)  # the frozen dataclass without its per-field __setattr__
        dm.__dict__.update(board=self.cfg.name, payload=payload, msg=msg, arrival_ns=now_ns)
        self.on_message(dm)

    def _explain_no_hello(self) -> None:
        """Say what the port showed instead of a hello: at warning level when it changes."""
        d = no_hello(bytes(self._seen), self.cfg.port, self.cfg.handshake_timeout_s, self._seen_frames)
        self.status.reason = d.short
        if d.text != self._said:
            self._said = d.text
            log.warning("%s: %s (retrying every %.1f s)", self.cfg.name, d.text, self.cfg.reconnect_s)
        else:
            log.debug("%s: still: %s", self.cfg.name, d.short)

    def _on_hello(self, hello: Hello, payload: bytes, now_ns: int) -> None:
        problem = check_hello(self.cfg, hello)
        if problem:
            self.state = "failed"
            self.on_event(LinkEvent(self.cfg.name, "error", problem, now_ns))
            log.error("%s: %s", self.cfg.name, problem)
            return
        self.hello = hello
        self._seq_restarted = True  # a (re)started board counts its frames from its own start
        self.state = "live"
        self.status.connected = True
        self.status.reason = ""
        self._said = ""
        if self._gap_reason:
            self.status.reconnects += 1
        self.on_message(DeviceMessage(self.cfg.name, payload, hello, now_ns))
        detail = f"{hello.board} firmware {hello.fw_version} protocol {PROTOCOL_MAJOR}.{hello.minor}"
        self.on_event(LinkEvent(self.cfg.name, "connected", detail, now_ns))
        log.info("%s: connected: %s", self.cfg.name, detail)
        _log_chips(self.cfg, hello)
        if self.cfg.params:
            self.send(
                SetParams, "set_params", params={int(Param[k.upper()]): v for k, v in self.cfg.params.items()}
            )

    def _check_seq(self, seq: int, now_ns: int) -> None:
        last = self._last_seq
        self._last_seq = seq
        restarted, self._seq_restarted = self._seq_restarted, False
        if last is None:
            return
        if restarted:  # a new hello: the board may have restarted its count
            assert self.hello is not None and self._last_sample_ns is not None
            # frames the board can have sent meanwhile (arrivals come in bursts: an upper bound);
            # seq numbers that claim more lost than that belong to a restarted count
            by_time = max(0, round((now_ns - self._last_sample_ns) / (self.hello.period_us * 1e3)) - 1)
            by_seq = (seq - last - 1) % SEQ_WRAP
            lost = by_seq if by_seq <= by_time + 2 else by_time
            self.status.dropped += lost
            self.on_event(LinkEvent(self.cfg.name, "gap", self._gap_reason or "restart", now_ns, lost))
            self._gap_reason = ""
            return
        lost = (seq - last - 1) % SEQ_WRAP
        if lost or self._gap_reason:
            self.status.dropped += lost
            reason = self._gap_reason or "sequence"
            self.on_event(LinkEvent(self.cfg.name, "gap", reason, now_ns, lost))
        self._gap_reason = ""


def chip_ids(h: Hello) -> list[str]:
    """Every chip's `mfr/dev` ids in config order (the first only, from an older firmware)."""
    mfrs = h.chip_mfrs if h.chip_mfrs is not None else (h.chip_mfr,)
    devs = h.chip_devs if h.chip_devs is not None else (h.chip_dev,)
    return [f"0x{m:04X}/0x{d:04X}" for m, d in zip(mfrs, devs, strict=False)]


def _log_chips(cfg: BoardConfig, hello: Hello) -> None:
    """Every chip's ids (hello chip_mfrs/chip_devs); one not answering (0) makes its channels untrusted."""
    ids = chip_ids(hello)
    log.info("%s: %d chip(s): %s", cfg.name, len(ids), " ".join(ids))
    if hello.chip_mfrs is not None and len(hello.chip_mfrs) != cfg.chips:
        log.warning("%s: the board reports %d chip(s), config chips = %d", cfg.name, len(ids), cfg.chips)
    for i, (m, d) in enumerate(zip(hello.chip_mfrs or (), hello.chip_devs or (), strict=False)):
        if m == 0 or d == 0:
            log.warning("%s: chip %d not answering (ids 0): its channels are not to be trusted", cfg.name, i)


def check_hello(cfg: BoardConfig, hello: Hello) -> str:
    """Why this board cannot serve this configuration ('' if it can); constant mismatches are logged.

    The hello's constants must lie in the ranges a firmware can report (HELLO_CHANNEL_RANGES,
    PARAM_RANGES): outside them pF cannot be computed (0 nH) or detection is silenced (a debounce
    of 2^64), so the board is refused, never served with null capacitances."""
    n = len(hello.channels)
    lo, hi = PARAM_RANGES["period_us"]
    if not lo <= hello.period_us <= hi:
        return f"hello period_us {hello.period_us} is outside {lo}..{hi}"
    for key, value in hello.params.items():
        name = enum_name(Param, key)
        if name in PARAM_RANGES and not PARAM_RANGES[name][0] <= value <= PARAM_RANGES[name][1]:
            lo, hi = PARAM_RANGES[name]
            return f"hello parameter {name} = {value} is outside {lo}..{hi}"
    for s in cfg.sensors:
        if s.channel >= n:
            return f"sensor {s.name} is on channel {s.channel} but the board has {n} channel(s)"
        ch = hello.channels[s.channel]
        for attr, (lo, hi) in HELLO_CHANNEL_RANGES.items():
            value = getattr(ch, attr)
            if not lo <= value <= hi:
                return f"hello channel {s.channel} ({s.name}) {attr} = {value} is outside {lo}..{hi}"
        mine = (s.l_nh, s.c_tank_ff, s.f_ref_hz, s.fin_sel)
        theirs = (ch.l_nh, ch.c_tank_ff, ch.f_ref_hz, ch.fin_sel)
        if mine != theirs:
            log.info(
                "%s: board reports %s for %s (config %s); using the board's", cfg.name, theirs, s.name, mine
            )
    return ""
