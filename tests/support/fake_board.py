"""A fake board on `socket://127.0.0.1:PORT` that speaks the real protocol (capskin.protocol).

For tests and for trying the daemon without Node: it answers request_hello with a hello, acks
commands, streams sample frames from a capacitance function, and can be unplugged, replugged and
made to send corrupt bytes. `move_reference(ch, pf)` moves a channel's reference and sends a
`reference_update` frame as the firmware does; `params` (by name) are what its hello reports, with
what set_params changed; it has one chip per 4 channels (every chip's ids in hello). The
device-side detection here is deliberately crude (a fixed reference); the real detector is the
firmware's and runs on the virtual board.
"""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Callable, Sequence

from capskin.protocol import (
    Ack,
    ChannelConfig,
    Deframer,
    Flag,
    Hello,
    Param,
    ProtocolError,
    ReferenceUpdate,
    RequestHello,
    Sample,
    SetParams,
    counts_to_pf,
    decode,
    encode,
    encode_frame,
    frame,
    pf_to_counts,
)
from capskin.protocol.keys import PROX_SCALE, SEQ_WRAP, T_WRAP_US, TANK_DEFAULTS

CHANNEL = ChannelConfig(name="e0", **TANK_DEFAULTS)


class FakeBoard:
    def __init__(
        self,
        c_pf: Callable[[float], Sequence[float]] = lambda t: (20.0, 20.0, 20.0, 20.0),
        n_channels: int = 4,
        period_s: float = 0.01,
        t0_us: int = 0,
        joints: Callable[[float], Sequence[float]] | None = None,
        major: int | None = None,
        touch_pf: float = 1.0,
        params: dict[str, int] | None = None,
    ) -> None:
        self.c_pf, self.n, self.period_s, self.joints = c_pf, n_channels, period_s, joints
        self.touch_pf = touch_pf
        self.major = major
        self.channels = tuple(
            ChannelConfig(f"e{i}", CHANNEL.l_nh, CHANNEL.c_tank_ff, CHANNEL.f_ref_hz, CHANNEL.fin_sel)
            for i in range(n_channels)
        )
        self.base_counts = [pf_to_counts(c, ch) for c, ch in zip(c_pf(0.0), self.channels, strict=True)]
        self._srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._srv.bind(("127.0.0.1", 0))
        self.port = self._srv.getsockname()[1]
        self.url = f"socket://127.0.0.1:{self.port}"
        self._srv.listen(1)
        self._srv.settimeout(0.05)
        self._conn: socket.socket | None = None
        self._plugged = threading.Event()
        self._plugged.set()
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self.seq = 0
        self.t0_us = t0_us
        self.start = time.monotonic()
        self.received: list[object] = []
        self.params: dict[int, int] = {int(Param[k.upper()]): v for k, v in (params or {}).items()}
        self.n_sent = 0
        self.n_connections = 0
        self._inject: list[bytes] = []
        self._thread = threading.Thread(target=self._run, name="fake-board", daemon=True)
        self._thread.start()

    # -- test controls --------------------------------------------------------------------------
    def unplug(self) -> None:
        self._plugged.clear()
        with self._lock:
            if self._conn is not None:
                self._conn.close()
                self._conn = None

    def replug(self) -> None:
        self._plugged.set()

    def move_reference(self, ch: int, c_pf: float, window: int = 100) -> ReferenceUpdate:
        """The device takes c_pf as channel ch's reference; a reference_update goes out before the
        next sample (when connected)."""
        new = pf_to_counts(c_pf, self.channels[ch])
        t_us = (self.t0_us + int(round(self.seq * self.period_s * 1e6))) % T_WRAP_US
        ru = ReferenceUpdate(ch=ch, old=self.base_counts[ch], new=new, window=window, t_us=t_us)
        self.base_counts[ch] = new
        self.inject(encode_frame(ru))
        return ru

    def inject(self, data: bytes) -> None:
        with self._lock:
            self._inject.append(data)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.unplug()
        self._srv.close()

    def __enter__(self) -> FakeBoard:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- the board ------------------------------------------------------------------------------
    def hello(self) -> Hello:
        chips = max(1, -(-self.n // 4))
        return Hello(
            chip_mfrs=(0x5449,) * chips,
            chip_devs=(0x3055,) * chips,
            fw_version="fake-0.1",
            board="fake",
            chip_mfr=0x5449,
            chip_dev=0x3055,
            channels=self.channels,
            period_us=int(self.period_s * 1e6),
            params=dict(self.params),
            max_frame=2060,
            n_joints=None,
        )

    def sample(self, t_s: float) -> Sample:
        raws, bases, proxs, flags = [], [], [], []
        for c, ch, base in zip(self.c_pf(t_s), self.channels, self.base_counts, strict=True):
            raw = pf_to_counts(c, ch)
            c0 = counts_to_pf(base, ch)
            d = c - c0
            f = int(Flag.BASE_VALID)
            prox = max(0, min(PROX_SCALE, int(PROX_SCALE * d / self.touch_pf)))
            if prox:
                f |= int(Flag.PROXIMITY) | int(Flag.FROZEN)
            if d > self.touch_pf:
                f |= int(Flag.CONTACT)
            raws.append(raw)
            bases.append(base)
            proxs.append(prox)
            flags.append(f)
        joints = None
        if self.joints is not None:
            joints = tuple(int(round(a * 1e6)) for a in self.joints(t_s))
        t_us = (self.t0_us + int(round(t_s * 1e6))) % T_WRAP_US
        return Sample(
            self.seq % SEQ_WRAP, t_us, tuple(raws), tuple(bases), tuple(proxs), tuple(flags), joints
        )

    def _payload(self, data: bytes) -> bytes:
        if self.major is None:
            return data
        import cbor2

        m = cbor2.loads(data)
        m[0] = self.major
        return frame(cbor2.dumps(m, canonical=True))

    def _send(self, conn: socket.socket, msg: object) -> None:
        data = encode_frame(msg) if self.major is None else self._payload(encode(msg))  # type: ignore[arg-type]
        conn.sendall(data)

    def _run(self) -> None:
        while not self._stop.is_set():
            conn = self._conn
            now = time.monotonic()
            k = int((now - self.start) / self.period_s)
            next_t = self.start + (k + 1) * self.period_s
            if k >= self.seq and conn is None:  # nobody listens: the board samples on, frames are lost
                self.seq = k + 1
            while k >= self.seq and conn is not None:
                # seq k at k periods; a thread the machine's load held up catches up instead of
                # skipping, so a connected host sees every frame however slow the machine is
                s = self.sample(self.seq * self.period_s)
                self.seq += 1
                try:
                    with self._lock:
                        for junk in self._inject:
                            conn.sendall(junk)
                        self._inject.clear()
                    self._send(conn, s)
                    self.n_sent += 1
                except OSError:
                    self._drop()
                    conn = None
            if conn is None:
                self._accept()
                continue
            self._read(conn)
            time.sleep(max(0.0, min(0.002, next_t - time.monotonic())))

    def _drop(self) -> None:
        with self._lock:
            if self._conn is not None:
                self._conn.close()
            self._conn = None

    def _accept(self) -> None:
        if not self._plugged.is_set():
            time.sleep(0.005)
            return
        try:
            conn, _ = self._srv.accept()
        except (TimeoutError, OSError):
            return
        conn.setblocking(False)
        self._deframer = Deframer()
        with self._lock:
            self._conn = conn
        self.n_connections += 1

    def _read(self, conn: socket.socket) -> None:
        try:
            data = conn.recv(4096)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            self._drop()
            return
        if not data:
            self._drop()
            return
        for payload in self._deframer.feed(data):
            try:
                msg = decode(payload)
            except ProtocolError:
                continue
            self.received.append(msg)
            try:
                if isinstance(msg, RequestHello):
                    self._send(conn, self.hello())
                elif isinstance(msg, SetParams):
                    self.params.update(msg.params)
                    self._send(conn, Ack(seq=msg.seq, cmd=int(type(msg).TYPE)))
                elif hasattr(msg, "seq") and type(msg).__name__ in ("Ping", "Recalibrate", "SetMotionMode"):
                    self._send(conn, Ack(seq=msg.seq, cmd=int(type(msg).TYPE)))
            except OSError:
                self._drop()
