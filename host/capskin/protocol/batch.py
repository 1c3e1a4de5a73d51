"""Batch decode of a byte stream (protocol/SPEC.md layers 1-3): frames straight into numpy arrays.

One compiled pass (numba) per read splits at 0x00, undoes COBS, checks CRC-16/XMODEM and parses
the common sample (the canonical map of keys 0..8, unsigned heads, values in range) into integer
arrays. It accepts only a strict subset of what `codec.decode` accepts, with the same values; any
other intact frame (a hello, an ack, a non-canonical or invalid sample) is handed back as a payload
for `codec.decode`, so every strictness rule stays in one place. Damage is counted exactly as
`framing.Deframer` counts it (the property test holds the two equal).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from capskin.protocol.codec import decode
from capskin.protocol.framing import DeframerStats, crc16_xmodem
from capskin.protocol.keys import MAX_FRAME
from capskin.protocol.messages import Message, Sample

# Status of an intact frame, written by the kernel.
SAMPLE = 0  # parsed into the integer arrays
OTHER = 1  # for codec.decode (payload kept)

# uint64 limits: numba compares uint64 with int64 as floats, which rounds near 2**63
_RAW_MAX = np.uint64((1 << 28) - 1)
_T_MAX = np.uint64((1 << 30) - 1)
_U16_MAX = np.uint64(0xFFFF)
_I63 = np.uint64((1 << 63) - 1)
_ZERO = np.uint64(0)


# CRC-16/XMODEM by table: entry i is the CRC of the single byte i (framing.crc16_xmodem)
_CRC_TABLE = np.array([crc16_xmodem(bytes([i])) for i in range(256)], np.uint16)


@numba.njit(cache=True)
def _head(b, p, end):  # noqa: ANN001, ANN202 - compiled
    """(major, argument, next position) of the item at b[p]; major -1 = not a definite head in bounds."""
    if p >= end:
        return -1, _ZERO, p
    ib = np.int64(b[p])
    ai = ib & 0x1F
    if ai < 24:
        return ib >> 5, np.uint64(ai), p + 1
    if ai > 27:
        return -1, _ZERO, p
    size = np.int64(1) << (ai - 24)
    if p + 1 + size > end:
        return -1, _ZERO, p
    arg = _ZERO
    for k in range(size):
        arg = (arg << np.uint64(8)) | np.uint64(b[p + 1 + k])
    return ib >> 5, arg, p + 1 + size


@numba.njit(cache=True)
def _uint_array(b, p, end, largest, ints, at):  # noqa: ANN001, ANN202 - compiled
    """Parse an array of unsigned integers <= largest into ints[at:]; (count, next p), count -1 = defer."""
    major, n, p = _head(b, p, end)
    if major != 4:
        return -1, p
    for k in range(n):
        major, v, p = _head(b, p, end)
        if major != 0 or v > largest:
            return -1, p
        ints[at + k] = np.int64(v)
    return np.int64(n), p


@numba.njit(cache=True)
def _parse_sample(b, p, end, ints, at, meta, f):  # noqa: ANN001, ANN202 - compiled
    """The canonical sample map at b[p:end] into ints[at:] and meta[f]; returns ints used, -1 = defer."""
    if end - p < 1:
        return -1
    head = b[p]
    if head != 0xA8 and head != 0xA9:  # a map of 8 or 9 entries, nothing else
        return -1
    # keys 0..3: v = 1, type = 2, seq, t_us (each key a one-byte head, ascending: no duplicates)
    if end - p < 6 or b[p + 1] != 0 or b[p + 2] != 1 or b[p + 3] != 1 or b[p + 4] != 2 or b[p + 5] != 2:
        return -1
    major, seq, q = _head(b, p + 6, end)
    if major != 0 or seq > _U16_MAX:
        return -1
    if q >= end or b[q] != 3:
        return -1
    major, t_us, q = _head(b, q + 1, end)
    if major != 0 or t_us > _T_MAX:
        return -1
    used = 0
    n_ch = -1
    for key, largest in ((4, _RAW_MAX), (5, _RAW_MAX), (6, _U16_MAX), (7, _U16_MAX)):
        if q >= end or b[q] != key:
            return -1
        n, q = _uint_array(b, q + 1, end, largest, ints, at + used)
        if n < 0 or (n_ch >= 0 and n != n_ch):
            return -1
        n_ch = n
        used += n
    n_j = -1
    if head == 0xA9:
        if q >= end or b[q] != 8:
            return -1
        major, n, q = _head(b, q + 1, end)
        if major != 4:
            return -1
        for k in range(n):
            major, v, q = _head(b, q, end)
            if (major != 0 and major != 1) or v > _I63:
                return -1  # beyond int64 (or a tag, a float): codec.decode's own path
            ints[at + used + k] = np.int64(v) if major == 0 else -1 - np.int64(v)
        n_j = n
        used += n
    if q != end:
        return -1  # bytes after the message: codec.decode names them
    meta[f, 2] = np.int64(seq)
    meta[f, 3] = np.int64(t_us)
    meta[f, 4] = n_ch
    meta[f, 5] = n_j
    meta[f, 6] = at
    return used


@numba.njit(cache=True)
def _decode_frames(buf, limit, first_oversize, table, out, ints, meta, runs, counts):  # noqa: ANN001, ANN202
    """Every frame of buf (which ends with a delimiter) into meta, one row per intact frame.

    meta[f] = (status SAMPLE/OTHER, payload start in out, seq, t_us, n_ch, n_j (-1 absent), ints
    offset, payload length); runs[r] = first row of each run of samples of one layout (any other
    frame is a run of its own); counts = (intact rows, runs, bad_cobs, bad_crc, oversize)."""
    f = 0
    n_runs = 0
    start = 0
    o = 0
    at = 0
    last_layout = -1
    bad_cobs = 0
    bad_crc = 0
    oversize = 0
    first = first_oversize
    for i in range(buf.shape[0]):
        if buf[i] != 0:
            continue
        length = i - start
        s = start
        start = i + 1
        if first:
            first = False
            oversize += 1  # its start was dropped when the pending bytes overflowed
            continue
        if length == 0:
            continue  # back-to-back delimiters: an empty frame, not damage
        if length > limit:
            oversize += 1
            continue
        # COBS (framing.cobs_decode): a block may not run past the end; a zero follows a block < 0xFF
        pos = s
        w = o
        bad = False
        while pos < i:
            code = buf[pos]
            stop = pos + code
            if stop > i:
                bad = True
                break
            for k in range(pos + 1, stop):
                out[w] = buf[k]
                w += 1
            pos = stop
            if code != 0xFF and pos < i:
                out[w] = 0
                w += 1
        if bad:
            bad_cobs += 1
            continue
        if w - o < 3:
            bad_crc += 1
            continue
        crc = 0
        for k in range(o, w - 2):
            crc = ((crc << 8) & 0xFFFF) ^ table[((crc >> 8) ^ out[k]) & 0xFF]
        if crc != (np.int64(out[w - 2]) << 8 | np.int64(out[w - 1])):
            bad_crc += 1
            continue
        meta[f, 1] = o
        meta[f, 7] = w - 2 - o
        used = _parse_sample(out, o, w - 2, ints, at, meta, f)
        if used < 0:
            meta[f, 0] = OTHER
            runs[n_runs] = f
            n_runs += 1
            last_layout = -1
        else:
            meta[f, 0] = SAMPLE
            layout = meta[f, 4] * 65536 + meta[f, 5] + 1
            if layout != last_layout:
                runs[n_runs] = f
                n_runs += 1
                last_layout = layout
            at += used
        f += 1
        o = w
    counts[0] = f
    counts[1] = n_runs
    counts[2] = bad_cobs
    counts[3] = bad_crc
    counts[4] = oversize


class SampleBlock:
    """Consecutive samples of one layout; its (frames, channels) integer arrays are views of the
    read's decoded rows, made when asked: a live read holds one frame, and `frame(i)` (what the
    session takes) needs none of them, two `tolist` calls instead."""

    __slots__ = ("_meta", "_rows", "_n_ch", "_n_j", "payload_buf")

    def __init__(self, meta: np.ndarray, rows: np.ndarray, n_ch: int, n_j: int, payload_buf: bytes) -> None:
        self._meta = meta  # the block's rows of the kernel's meta (seq, t_us, payload start, length)
        self._rows = rows  # (frames, 4 * n_ch + joints): raw, base, prox, flags, joints
        self._n_ch = n_ch
        self._n_j = n_j  # -1: the frames carry no joints
        self.payload_buf = payload_buf  # the read's payloads, back to back

    def __len__(self) -> int:
        return len(self._meta)

    @property
    def seq(self) -> np.ndarray:
        return self._meta[:, 2]

    @property
    def t_us(self) -> np.ndarray:
        return self._meta[:, 3]

    @property
    def raw(self) -> np.ndarray:
        return self._rows[:, 0 : self._n_ch]

    @property
    def base(self) -> np.ndarray:
        return self._rows[:, self._n_ch : 2 * self._n_ch]

    @property
    def prox(self) -> np.ndarray:
        return self._rows[:, 2 * self._n_ch : 3 * self._n_ch]

    @property
    def flags(self) -> np.ndarray:
        return self._rows[:, 3 * self._n_ch : 4 * self._n_ch]

    @property
    def joints_urad(self) -> np.ndarray | None:
        """(frames, joints), None when the frames carry no joints."""
        return self._rows[:, 4 * self._n_ch :] if self._n_j >= 0 else None

    @property
    def payload_span(self) -> np.ndarray:
        """(frames, 2): start and length of each frame's payload in payload_buf."""
        return self._meta[:, 1::6]

    def payload(self, i: int) -> bytes:
        """Frame i's payload, byte-exact (what a recording keeps)."""
        return self.frame(i)[0]

    def sample(self, i: int) -> Sample:
        """Row i as the typed message codec.decode gives for the same payload."""
        return self.frame(i)[1]

    def frame(self, i: int) -> tuple[bytes, Sample]:
        """Frame i's payload and its Sample, from one meta row and one data row as Python ints."""
        _, start, seq, t_us, _, _, _, length = self._meta[i].tolist()
        v = self._rows[i].tolist()
        n = self._n_ch
        sample = object.__new__(Sample)  # the frozen dataclass' fields without its per-field __setattr__
        sample.__dict__.update(
            seq=seq,
            t_us=t_us,
            raw=tuple(v[:n]),
            base=tuple(v[n : 2 * n]),
            prox=tuple(v[2 * n : 3 * n]),
            flags=tuple(v[3 * n : 4 * n]),
            joints_urad=tuple(v[4 * n :]) if self._n_j >= 0 else None,
        )
        return self.payload_buf[start : start + length], sample


@dataclass(frozen=True)
class Other:
    """An intact frame that is not a common sample: its payload, for codec.decode."""

    payload: bytes

    def decode(self) -> Message:
        return decode(self.payload)


Item = SampleBlock | Other


class BatchDecoder:
    """Deframer + decode for a stream: `feed(data)` returns sample blocks and other frames in order.

    Same bounds and counters as framing.Deframer (max_frame on the wire, delimiter included).
    `reuse=True` (the board session, which hands every block on before it reads again): the kernel's
    scratch arrays are kept from one feed to the next, so a block's arrays hold only until the next
    feed (payloads and `sample(i)` are copies and stay).
    """

    def __init__(self, max_frame: int = MAX_FRAME, reuse: bool = False) -> None:
        self.max_frame = max_frame
        self.stats = DeframerStats()
        self._pending = b""
        self._overflow = False
        self._counts = np.zeros(5, np.int64)
        self._reuse = reuse
        self._scratch: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None

    def feed(self, data: bytes | bytearray | memoryview) -> list[Item]:
        """Sample blocks and other frames completed by data, in order."""
        self.stats.bytes_in += len(data)
        data = bytes(data)
        last = data.rfind(0)
        if last == -1:
            self._keep(data)
            return []
        buf = self._pending + data[: last + 1] if self._pending else data[: last + 1]
        first_oversize = self._overflow
        self._pending = b""
        self._overflow = False
        self._keep(data[last + 1 :])
        return self._decode(buf, first_oversize)

    def _keep(self, tail: bytes) -> None:
        if self._overflow or not tail:
            return
        self._pending += tail
        if len(self._pending) > self.max_frame - 1:
            self._pending = b""
            self._overflow = True

    def _decode(self, buf: bytes, first_oversize: bool) -> list[Item]:
        n = len(buf)
        n_frames = buf.count(0)
        out, ints, meta, runs = self._arrays(n, n_frames)
        counts = self._counts
        _decode_frames(
            np.frombuffer(buf, np.uint8),
            self.max_frame - 1,
            first_oversize,
            _CRC_TABLE,
            out,
            ints,
            meta,
            runs,
            counts,
        )
        n_rows, n_runs, bad_cobs, bad_crc, oversize = counts.tolist()
        stats = self.stats
        stats.ok += n_rows
        stats.bad_cobs += bad_cobs
        stats.bad_crc += bad_crc
        stats.oversize += oversize
        runs[n_runs] = n_rows
        return _items(meta, runs[: n_runs + 1].tolist(), out[:n].tobytes(), ints)

    def _arrays(self, n: int, n_frames: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The kernel's out bytes and ints (n each: a value takes at least one byte), meta rows and
        run starts; with `reuse`, the kept ones (grown when a read is larger)."""
        got = self._scratch
        if got is not None and len(got[0]) >= n and len(got[2]) >= n_frames:
            return got
        if self._reuse:
            n, n_frames = max(n, 4096), max(n_frames, 64)
        arrays = (
            np.empty(n, np.uint8),
            np.empty(n, np.int64),
            np.empty((n_frames, 8), np.int64),
            np.empty(n_frames + 1, np.int64),
        )
        if self._reuse:
            self._scratch = arrays
        return arrays


def _items(meta: np.ndarray, bounds: list[int], out: bytes, ints: np.ndarray) -> list[Item]:
    items: list[Item] = []
    for a, b in zip(bounds[:-1], bounds[1:], strict=False):
        status, start, _seq, _t, n_ch, n_j, at, length = meta[a].tolist()
        if status != SAMPLE:
            items.append(Other(out[start : start + length]))
            continue
        width = 4 * n_ch + max(n_j, 0)
        rows = ints[at : at + (b - a) * width].reshape(b - a, width)
        items.append(SampleBlock(meta[a:b], rows, n_ch, n_j, out))
    return items
