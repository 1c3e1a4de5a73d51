"""Host commands: read frames without blocking, decode, validate, apply, answer with ack or nack.

    cmds = Commands(app)   # app: main.App (set_params, trackers, n, running, motion, send, ...)
    cmds.poll()            # every App.step(): one non-blocking serial.readinto, then each frame

A command is validated before anything is applied; a nack names the problem (keys.E_* code and a
detail). Bad frames are counted by the Deframer (`bad_crc`, `bad_cobs`), not answered.
"""

import keys as K
import messages
import wire

_RX_BYTES = 64  # bytes read per poll; the Deframer keeps partial frames across polls


class Commands:
    def __init__(self, app):
        self.app = app
        self.rx = bytearray(_RX_BYTES)
        self.deframer = wire.Deframer(K.MAX_FRAME)

    def poll(self):
        n = self.app.serial.readinto(self.rx)
        if not n:
            return
        for payload in self.deframer.feed(self.rx, n):
            self.handle(bytes(payload))

    def handle(self, payload):
        """One intact frame from the host: ack (then hello for request_hello) or nack."""
        app = self.app
        try:
            msg_type, body = wire.decode_message(payload)
        except Exception as e:  # noqa: BLE001 - any bad command gets its nack, never a fault
            text = _text(e)
            code = K.E_UNKNOWN_TYPE if "unknown message type" in text else K.E_BAD_MESSAGE
            app.send(K.MSG_NACK, messages.nack(0, 0, code, text))
            return
        seq = body.get(K.K_SEQ, 0)
        try:
            self.apply(msg_type, body)
        except ValueError as e:
            text = _text(e)
            code = K.E_UNKNOWN_PARAM if "unknown parameter" in text else K.E_OUT_OF_RANGE
            if text.startswith("channel"):
                code = K.E_BAD_CHANNEL
            app.send(K.MSG_NACK, messages.nack(seq, msg_type, code, text))
            return
        except Exception as e:  # noqa: BLE001 - e.g. OverflowError of a 64-bit value: still one answer
            app.send(K.MSG_NACK, messages.nack(seq, msg_type, K.E_INTERNAL, _text(e)))
            return
        app.send(K.MSG_ACK, messages.ack(seq, msg_type, app.clock.ticks_us()))
        if msg_type == K.MSG_REQUEST_HELLO:
            app.send_hello()

    def apply(self, msg_type, body):
        """Carry out one command; ValueError (naming the problem) if it is not valid."""
        app = self.app
        if msg_type == K.MSG_SET_PARAMS:
            by_name = {}
            for key in body[K.K_PARAMS]:
                if key >= len(K.PARAM_NAMES):
                    raise ValueError("unknown parameter key %d" % key)
                by_name[K.PARAM_NAMES[key]] = body[K.K_PARAMS][key]
            app.set_params(by_name)
        elif msg_type == K.MSG_RECALIBRATE:
            ch = body.get(K.K_CH)
            if ch is not None and ch >= app.n:
                raise ValueError("channel %d: this board has %d" % (ch, app.n))
            for i, t in enumerate(app.trackers):
                if ch is None or ch == i:
                    t.recalibrate()
        elif msg_type == K.MSG_SET_MOTION_MODE:
            if body[K.K_MODE] not in (K.MOTION_UNKNOWN, K.MOTION_STILL, K.MOTION_MOVING):
                raise ValueError("mode %d unknown" % body[K.K_MODE])
            app.motion = body[K.K_MODE]
            for t in app.trackers:  # moving: the window waits; still/unknown: it restarts
                t.set_moving(app.motion == K.MOTION_MOVING)
        elif msg_type == K.MSG_STOP:
            app.running = False
        elif msg_type in (K.MSG_PING, K.MSG_REQUEST_HELLO):
            pass
        else:
            raise ValueError("message type %d is not a command" % msg_type)


def _text(e):
    """The exception's text, cut to what a nack can carry (max_payload)."""
    text = str(e)
    return text[:120] if text else type(e).__name__
