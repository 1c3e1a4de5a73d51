"""Bodies of the board's allocating messages: hello, fault, ack, nack, reference_update, params.

Pure functions of the values they report (no I/O); `main.App` frames and sends them with
`wire.encode_frame`. Not on the sample path: each allocates (dicts, strings).
"""

import keys as K
from capskin_version import FIRMWARE_VERSION

DETAIL_MAX = 120  # characters of a fault/nack detail kept (a frame stays well under MAX_FRAME)


def params(trackers, period_us):
    """Parameters by their integer key (keys.PARAM_NAMES order), as hello reports them."""
    p = trackers[0].params() if trackers else {}
    p["period_us"] = period_us
    out = {}
    for key, name in enumerate(K.PARAM_NAMES):
        if name in p:
            out[key] = p[name]
    return out


def hello(config, trackers, chip_ids, period_us):
    """hello body: channel constants, every chip's ids ((mfr, dev), 0 = not answering), params."""
    chans = []
    for i, ch in enumerate(config["channels"]):
        t = trackers[i]
        chans.append(
            {
                K.K_NAME: ch["name"],
                K.K_L_NH: t.l_nh,
                K.K_C_TANK_FF: t.c_tank_ff,
                K.K_F_REF_HZ: t.f_ref_hz,
                K.K_FIN_SEL: t.fin_sel,
            }
        )
    mfr = [m for m, _ in chip_ids]
    dev = [d for _, d in chip_ids]
    return {
        K.K_MINOR: K.PROTOCOL_MINOR,
        K.K_FW_VERSION: FIRMWARE_VERSION,
        K.K_BOARD: config["board"],
        K.K_CHIP_MFR: mfr[0] if mfr else 0,
        K.K_CHIP_DEV: dev[0] if dev else 0,
        K.K_CHIP_MFRS: mfr,
        K.K_CHIP_DEVS: dev,
        K.K_CHANNELS: chans,
        K.K_PERIOD_US: period_us,
        K.K_PARAMS: params(trackers, period_us),
        K.K_MAX_FRAME: K.MAX_FRAME,
    }


def fault(source, code, detail, ch=None):
    body = {K.K_SOURCE: source, K.K_CODE: code, K.K_DETAIL: detail[:DETAIL_MAX]}
    if ch is not None:
        body[K.K_CH] = ch
    return body


def ack(seq, cmd, t_us):
    return {K.K_SEQ: seq, K.K_CMD: cmd, K.K_T_US: t_us}


def nack(seq, cmd, code, detail):
    return {K.K_SEQ: seq, K.K_CMD: cmd, K.K_CODE: code, K.K_DETAIL: detail[:DETAIL_MAX]}


def reference_update(ch, tracker, t_us):
    """reference_update body for a tracker's pending event (standstill.Channel.event)."""
    return {
        K.K_CH: ch,
        K.K_OLD: tracker.ev_old,
        K.K_NEW: tracker.ev_new,
        K.K_WINDOW: tracker.n,
        K.K_T_US: t_us,
        K.K_REASON: tracker.event,
    }
