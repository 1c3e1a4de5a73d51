"""capskin wire protocol v1 on the device: CBOR messages, CRC-16/XMODEM, COBS frames.

See protocol/SPEC.md. The sample path (SamplePacker.pack) and the receive path per byte
(Deframer.feed) work in small ints on preallocated buffers and allocate nothing; control
messages (encode_frame, decode_message) are rare and may allocate.
"""

import math
import struct
from array import array

import keys as K


def _make_table():
    # CRC-16/XMODEM: poly 0x1021, init 0x0000, no reflection, xorout 0x0000, check 0x31C3.
    table = array("H", bytes(512))
    for i in range(256):
        c = i << 8
        for _ in range(8):
            c = ((c << 1) ^ 0x1021) if c & 0x8000 else (c << 1)
        table[i] = c & 0xFFFF
    return table


_CRC = _make_table()
_SMALL_MAX = 0x3FFFFFFF  # largest value the sample path accepts: a small int on every port


def crc16(buf, n, crc=0):
    """CRC-16/XMODEM of buf[:n], continuing from crc."""
    t = _CRC
    for i in range(n):
        crc = ((crc << 8) & 0xFFFF) ^ t[(crc >> 8) ^ buf[i]]
    return crc


def _head(b, p, major, v):
    """Write a CBOR head (shortest form, RFC 8949 s4.2.1) for 0 <= v < 2^32 at b[p]; return the end."""
    m = major << 5
    if v < 24:
        b[p] = m | v
        return p + 1
    if v < 0x100:
        b[p] = m | 24
        b[p + 1] = v
        return p + 2
    if v < 0x10000:
        b[p] = m | 25
        b[p + 1] = v >> 8
        b[p + 2] = v & 0xFF
        return p + 3
    b[p] = m | 26
    b[p + 1] = (v >> 24) & 0xFF
    b[p + 2] = (v >> 16) & 0xFF
    b[p + 3] = (v >> 8) & 0xFF
    b[p + 4] = v & 0xFF
    return p + 5


def _uints(b, p, vals, n, limit):
    """A CBOR array of n uints, each <= limit (raises ValueError otherwise)."""
    p = _head(b, p, 4, n)
    for i in range(n):
        v = vals[i]
        if v < 0 or v > limit:
            raise ValueError("sample value out of range")
        p = _head(b, p, 0, v)
    return p


def _ints(b, p, vals, n):
    """A CBOR array of n signed ints with |v| < 2^30."""
    p = _head(b, p, 4, n)
    for i in range(n):
        v = vals[i]
        if v >= 0:
            if v > _SMALL_MAX:
                raise ValueError("joint angle out of range")
            p = _head(b, p, 0, v)
        else:
            if v < -_SMALL_MAX:
                raise ValueError("joint angle out of range")
            p = _head(b, p, 1, -1 - v)
    return p


def _frame(src, n, dst):
    """COBS-encode src[:n] + CRC-16/XMODEM (big-endian) into dst, add the 0x00; return the length."""
    t = _CRC
    crc = 0
    last = n + 1
    code_pos = 0
    code = 1
    o = 1
    for i in range(n + 2):
        if i < n:
            c = src[i]
            crc = ((crc << 8) & 0xFFFF) ^ t[(crc >> 8) ^ c]
        elif i == n:
            c = crc >> 8
        else:
            c = crc & 0xFF
        if c == 0:
            dst[code_pos] = code
            code_pos = o
            o += 1
            code = 1
        else:
            dst[o] = c
            o += 1
            code += 1
            if code == 0xFF and i != last:
                dst[code_pos] = 0xFF
                code_pos = o
                o += 1
                code = 1
    dst[code_pos] = code
    dst[o] = 0
    return o + 1


def _head_len(v):
    return 1 if v < 24 else 2 if v < 0x100 else 3 if v < 0x10000 else 5


def _cobs_max(n):
    """Largest COBS encoding of n bytes, delimiter included."""
    return n + n // 254 + 2


# the sample's key bytes and envelope, from the generated table (module globals: no allocation)
_K_V, _K_TYPE, _K_SEQ, _K_T_US = K.K_V, K.K_TYPE, K.K_SEQ, K.K_T_US
_K_RAW, _K_BASE, _K_PROX, _K_FLAGS, _K_JOINTS = K.K_RAW, K.K_BASE, K.K_PROX, K.K_FLAGS, K.K_JOINTS
_MAJOR, _MSG_SAMPLE = K.PROTOCOL_MAJOR, K.MSG_SAMPLE


class SamplePacker:
    """Packs sample frames into its own buffer; pack() allocates nothing.

    A memoryview slice would allocate, so one view per reachable frame length is made here.
    """

    def __init__(self, n_channels, n_joints=0):
        self.n_channels = n_channels
        self.n_joints = n_joints
        # map head + v + type, seq, t_us, then 4 (or 5) keyed arrays: shortest and longest forms
        lo = 5 + 2 + 2 + 4 * (1 + _head_len(n_channels)) + 4 * n_channels
        hi = 5 + 4 + 6 + 4 * (1 + _head_len(n_channels)) + 16 * n_channels
        if n_joints:
            lo += 1 + _head_len(n_joints) + n_joints
            hi += 1 + _head_len(n_joints) + 5 * n_joints
        self._pay = bytearray(hi)
        self._out = bytearray(_cobs_max(hi + 2))
        self._lo = lo + 4  # smallest frame: payload + CRC + one COBS code + delimiter
        mv = memoryview(self._out)
        self._views = [mv[:k] for k in range(self._lo, _cobs_max(hi + 2) + 1)]
        self._map_head = 0xA0 | (9 if n_joints else 8)

    def pack(self, seq, t_us, raw, base, prox, flags, joints=None):
        """Frame one sample (seq wraps at 2^16, t_us at 2^30); the view is valid until the next pack()."""
        b = self._pay
        n = self.n_channels
        # every sample key is 0..23 (gen_keys.py checks), so each is its own one-byte CBOR head
        b[0] = self._map_head
        b[1] = _K_V
        b[2] = _MAJOR
        b[3] = _K_TYPE
        b[4] = _MSG_SAMPLE
        b[5] = _K_SEQ
        p = _head(b, 6, 0, seq & 0xFFFF)
        b[p] = _K_T_US
        p = _head(b, p + 1, 0, t_us & 0x3FFFFFFF)
        b[p] = _K_RAW
        p = _uints(b, p + 1, raw, n, _SMALL_MAX)
        b[p] = _K_BASE
        p = _uints(b, p + 1, base, n, _SMALL_MAX)
        b[p] = _K_PROX
        p = _uints(b, p + 1, prox, n, 0xFFFF)
        b[p] = _K_FLAGS
        p = _uints(b, p + 1, flags, n, 0xFFFF)
        if self.n_joints:
            if joints is None:
                raise ValueError("packer made for joints: joints missing")
            b[p] = _K_JOINTS
            p = _ints(b, p + 1, joints, self.n_joints)
        return self._views[_frame(b, p, self._out) - self._lo]


# ---- control messages (allocate) ----


def _enc(out, v):
    if isinstance(v, bool) or v is None:
        raise ValueError("wire carries no bool/None")
    if isinstance(v, int):
        if v >= 0:
            _enc_head(out, 0, v)
        else:
            _enc_head(out, 1, -1 - v)
    elif isinstance(v, str):
        data = v.encode()
        _enc_head(out, 3, len(data))
        out.extend(data)
    elif isinstance(v, (bytes, bytearray)):
        _enc_head(out, 2, len(v))
        out.extend(v)
    elif isinstance(v, (list, tuple)):
        _enc_head(out, 4, len(v))
        for x in v:
            _enc(out, x)
    elif isinstance(v, dict):
        _enc_head(out, 5, len(v))
        for k in sorted(v):  # int keys ascending = deterministic CBOR order
            _enc(out, k)
            _enc(out, v[k])
    else:
        raise ValueError("cannot encode " + str(type(v)))


def _enc_head(out, major, v):
    tmp = bytearray(9)
    if v >= 0x100000000:
        tmp[0] = (major << 5) | 27
        for i in range(8):
            tmp[8 - i] = (v >> (8 * i)) & 0xFF
        out.extend(tmp)
    else:
        out.extend(tmp[: _head(tmp, 0, major, v)])


def encode_message(msg_type, body):
    """The CBOR payload (deterministic) of a message: envelope v/type plus the body keys."""
    m = dict(body)
    m[K.K_V] = K.PROTOCOL_MAJOR
    m[K.K_TYPE] = msg_type
    out = bytearray()
    _enc(out, m)
    if len(out) > K.MAX_PAYLOAD:
        raise ValueError("message of %d bytes exceeds max_payload %d" % (len(out), K.MAX_PAYLOAD))
    return out


def encode_frame(msg_type, body):
    """A complete frame (COBS + CRC + 0x00) for a control message."""
    pay = encode_message(msg_type, body)
    out = bytearray(_cobs_max(len(pay) + 2))
    return bytes(memoryview(out)[: _frame(pay, len(pay), out)])


def _dec(b, p, depth):
    """Decode one CBOR item at b[p]; return (value, end). Integers, text, bytes, arrays, maps only."""
    if p >= len(b):
        raise ValueError("truncated CBOR")
    ib = b[p]
    major = ib >> 5
    ai = ib & 0x1F
    p += 1
    if ai < 24:
        v = ai
    elif ai < 28:
        size = 1 << (ai - 24)
        if p + size > len(b):
            raise ValueError("truncated CBOR")
        v = 0
        for i in range(size):
            v = (v << 8) | b[p + i]
        p += size
    elif ai == 31:
        raise ValueError("indefinite-length CBOR is not deterministic CBOR")
    else:
        raise ValueError("reserved CBOR item 0x%02x" % ib)
    if major == 0:
        return v, p
    if major == 1:
        return -1 - v, p
    if major == 2 or major == 3:
        if p + v > len(b):
            raise ValueError("truncated CBOR")
        data = bytes(b[p : p + v])
        return (data.decode() if major == 3 else data), p + v
    if depth > 4:
        raise ValueError("CBOR nested too deep")
    if major == 4:
        items = []
        for _ in range(v):
            x, p = _dec(b, p, depth + 1)
            items.append(x)
        return items, p
    if major == 5:
        m = {}
        for _ in range(v):
            k, p = _dec(b, p, depth + 1)
            if not isinstance(k, (int, str)):
                raise ValueError("CBOR map key must be an integer or text")
            if k in m:  # SPEC: deterministic CBOR has no duplicate keys (last-wins would hide one)
                raise ValueError("duplicate map key %s" % _short(k))
            x, p = _dec(b, p, depth + 1)
            m[k] = x
        return m, p
    if major == 6:  # a tag: kept as a tuple, which no known key accepts
        x, p = _dec(b, p, depth + 1)
        return ("tag", v, x), p
    # major 7: simple values and floats (only in keys this side ignores; known keys reject them)
    if ai == 20 or ai == 21:
        return ai == 21, p
    if ai == 22 or ai == 23:
        return None, p
    if ai == 25:
        return _half(v), p
    if ai == 26:
        return struct.unpack(">f", v.to_bytes(4, "big"))[0], p
    if ai == 27:
        return struct.unpack(">d", v.to_bytes(8, "big"))[0], p
    raise ValueError("unsupported CBOR simple value %d" % v)


def _half(h):
    exp = (h >> 10) & 0x1F
    mant = h & 0x3FF
    if exp == 0:
        x = math.ldexp(mant, -24)
    elif exp == 31:
        x = math.inf if mant == 0 else math.nan
    else:
        x = math.ldexp(mant + 1024, exp - 25)
    return -x if h & 0x8000 else x


# Known keys per message: (key, kind, required, largest), generated into keys.py from the table's
# [layout]; kinds: u uint, i int, s text, d {uint: int}, U [uint], I [int], C [channel map]. Other
# keys are ignored (extension point).
_U, _I, _S, _D, _LU, _LI, _LC = "u", "i", "s", "d", "U", "I", "C"
_SCHEMA = K.LAYOUTS
_CHANNEL = K.LAYOUT_CHANNEL


def _short(v):
    """A received value for an error text, cut short (a nack must fit max_payload)."""
    text = "%r" % (v,)
    return text if len(text) <= 40 else text[:37] + "..."


def _is_int(v):
    return isinstance(v, int) and not isinstance(v, bool)


def _uint_ok(v, largest):
    return _is_int(v) and v >= 0 and (largest is None or v <= largest)


def _kind_ok(kind, v, largest):
    if kind == _U:
        return _uint_ok(v, largest)
    if kind == _I:
        return _is_int(v)
    if kind == _S:
        return isinstance(v, str)
    if kind == _D:
        if not isinstance(v, dict):
            return False
        for k in v:
            if not (_uint_ok(k, None) and _is_int(v[k])):
                return False
        return True
    if not isinstance(v, list):
        return False
    for i in range(len(v)):
        x = v[i]
        if kind == _LC:
            if not isinstance(x, dict):
                return False
            v[i] = _check(x, _CHANNEL, "channel")
        elif not _kind_ok(_U if kind == _LU else _I, x, largest):
            return False
    return True


def _check(body, schema, what):
    """The known keys of body, type- and range-checked; unknown keys are dropped (extension point)."""
    out = {}
    for key, kind, required, largest in schema:
        if key in body:
            if not _kind_ok(kind, body[key], largest):
                raise ValueError("%s: key %d has the wrong type or is out of range" % (what, key))
            out[key] = body[key]
        elif required:
            raise ValueError("%s: key %d missing" % (what, key))
    return out


def decode_message(payload):
    """(msg_type, body) of a CBOR payload; raises ValueError naming the problem."""
    m, end = _dec(payload, 0, 0)
    if end != len(payload):
        raise ValueError("%d bytes after the CBOR message" % (len(payload) - end))
    if not isinstance(m, dict):
        raise ValueError("message is not a CBOR map")
    v = m.get(K.K_V)
    if v is None:
        raise ValueError("no protocol major version (key 0); this firmware speaks %d" % K.PROTOCOL_MAJOR)
    if not _is_int(v) or v != K.PROTOCOL_MAJOR:  # 1.0 and true equal 1 but are not the literal
        raise ValueError(
            "protocol major version %s not supported (this firmware speaks %d)"
            % (_short(v), K.PROTOCOL_MAJOR)
        )
    msg_type = m.get(K.K_TYPE)
    schema = _SCHEMA.get(msg_type) if _is_int(msg_type) else None
    if schema is None:
        raise ValueError("unknown message type %s" % _short(msg_type))
    m = _check(m, schema, "message type %d" % msg_type)
    if msg_type == K.MSG_SAMPLE:
        n = len(m[K.K_RAW])
        if len(m[K.K_BASE]) != n or len(m[K.K_PROX]) != n or len(m[K.K_FLAGS]) != n:
            raise ValueError("sample: per-channel arrays differ in length")
    return msg_type, m


class Deframer:
    """Splits a byte stream at 0x00, COBS-decodes and CRC-checks frames into one preallocated buffer.

    Damaged frames are counted (bad_crc, bad_cobs, oversize) and skipped; decoding resumes at the
    next delimiter. Nothing is allocated per byte: feed() makes one generator per call and one
    memoryview per intact frame.
    """

    def __init__(self, max_frame=K.MAX_FRAME):
        self.max_frame = max_frame
        self._buf = bytearray(max_frame)
        self._mv = memoryview(self._buf)
        self.ok = 0
        self.bad_crc = 0
        self.bad_cobs = 0
        self.oversize = 0
        self._reset()

    def _reset(self):
        self._len = 0  # decoded bytes so far
        self._enc = 0  # encoded bytes so far
        self._left = 0  # data bytes left in the current COBS block
        self._code = 0  # current COBS code, 0 = none yet
        self._bad = 0  # 1 = COBS error, 2 = oversize: skip to the delimiter

    def feed(self, data, n=None):
        """Yield the payload (memoryview, valid until the next frame) of each intact frame in data[:n]."""
        if n is None:
            n = len(data)
        buf = self._buf
        limit = self.max_frame - 1
        for i in range(n):
            c = data[i]
            if c == 0:
                bad = self._bad
                size = self._len
                if bad == 1 or self._left:
                    self.bad_cobs += 1
                elif bad == 2:
                    self.oversize += 1
                elif self._code:
                    if size >= 3 and crc16(buf, size - 2) == (buf[size - 2] << 8) | buf[size - 1]:
                        self.ok += 1
                        self._reset()
                        yield self._mv[: size - 2]
                        continue
                    self.bad_crc += 1
                self._reset()
                continue
            if self._bad:
                continue
            self._enc += 1
            if self._enc > limit:
                self._bad = 2
                continue
            if self._left:
                buf[self._len] = c
                self._len += 1
                self._left -= 1
            else:
                if self._code and self._code != 0xFF:
                    buf[self._len] = 0
                    self._len += 1
                self._code = c
                self._left = c - 1
