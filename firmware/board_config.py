"""Board configuration (`/capskin_board.json`): chips, named channels, parameters, pins; safe defaults.

    config, errors = board_config.load()          # errors: ["chips[0].address: 7, valid 0x2a/0x2b", ...]
    config, errors = board_config.validate(obj)   # obj: a dict (already parsed)

Each top-level field is checked on its own; a bad one is replaced by its default and named in
`errors` (main.py sends each as a `fault`). Chips and channels must agree (one channel entry per
chip channel, in order); if they do not, both fall back to the defaults.
"""

import json

import keys as K

PATH = "/capskin_board.json"

CHIP_DEFAULT = {
    "bus": 0,
    "address": 0x2A,
    "channels": 4,
    "rcount": 0x1700,  # 4 channels in 9.4 ms at 40 MHz: 100 Hz
    "settlecount": 10,
    "fin_sel": K.FIN_SEL_DEFAULT,
    "fref_divider": 1,
    "idrive": 15,
    "deglitch": 5,
    "external_clock": True,
    "f_clk_hz": K.F_REF_HZ_DEFAULT,  # with fref_divider 1: the tank table's f_ref_hz
}
# (low, high) per integer chip field; booleans separately
_CHIP_RANGES = {
    "bus": (0, 7),
    "channels": (1, 4),
    "rcount": (0x100, 0xFFFF),
    "settlecount": (0, 0xFFFF),
    "fin_sel": K.TANK["fin_sel"][1:],
    "fref_divider": (1, 0x3FF),
    "idrive": (0, 31),
    "deglitch": (1, 7),
    "f_clk_hz": (1_000_000, 60_000_000),
}
CHANNEL_DEFAULT = {"name": "", "l_nh": K.L_NH_DEFAULT, "c_tank_ff": K.C_TANK_FF_DEFAULT}


def defaults():
    return {
        "board": "capskin",
        "buses": [{"kind": "machine", "id": 0, "scl": None, "sda": None, "freq": 400_000}],
        "chips": [dict(CHIP_DEFAULT)],
        "channels": [dict(CHANNEL_DEFAULT, name="ch%d" % i) for i in range(4)],
        "params": {},
        "period_us": K.PARAMS["period_us"][0],
        "contact_pin": None,
        "contact_active_high": True,
        "watchdog_ms": 0,
    }


def _int(v, lo, hi, where):
    if not isinstance(v, int) or isinstance(v, bool) or not lo <= v <= hi:
        raise ValueError("%s: %r, valid integer %d..%d" % (where, v, lo, hi))
    return v


def _list_of_dicts(v, where):
    if not isinstance(v, list) or not v or not all(isinstance(x, dict) for x in v):
        raise ValueError("%s: expected a non-empty list of objects" % where)
    return v


def _buses(v):
    out = []
    for i, b in enumerate(_list_of_dicts(v, "buses")):
        where = "buses[%d]" % i
        kind = b.get("kind", "machine")
        if kind not in ("machine", "soft", "smbus2"):
            raise ValueError("%s.kind: %r, valid machine/soft/smbus2" % (where, kind))
        e = {"kind": kind, "id": b.get("id", 0), "scl": b.get("scl"), "sda": b.get("sda")}
        e["freq"] = _int(b.get("freq", 400_000), 10_000, 1_000_000, where + ".freq")
        _int(e["id"], 0, 255, where + ".id")
        for pin in ("scl", "sda"):
            if e[pin] is not None:
                _int(e[pin], 0, 255, "%s.%s" % (where, pin))
        out.append(e)
    return out


def _chips(v):
    out = []
    for i, c in enumerate(_list_of_dicts(v, "chips")):
        where = "chips[%d]" % i
        e = dict(CHIP_DEFAULT)
        for k in c:
            if k not in CHIP_DEFAULT:
                raise ValueError("%s.%s: unknown field" % (where, k))
            e[k] = c[k]
        if e["address"] not in (0x2A, 0x2B):
            raise ValueError("%s.address: %r, valid 42 (0x2a) or 43 (0x2b)" % (where, e["address"]))
        for k in _CHIP_RANGES:
            _int(e[k], _CHIP_RANGES[k][0], _CHIP_RANGES[k][1], "%s.%s" % (where, k))
        if e["deglitch"] not in (1, 4, 5, 7):
            raise ValueError("%s.deglitch: %r, valid 1, 4, 5, 7" % (where, e["deglitch"]))
        if not isinstance(e["external_clock"], bool):
            raise ValueError("%s.external_clock: %r, expected true/false" % (where, e["external_clock"]))
        for j in range(i):
            if out[j]["bus"] == e["bus"] and out[j]["address"] == e["address"]:
                raise ValueError("%s.address: 0x%x already used on bus %d" % (where, e["address"], e["bus"]))
        out.append(e)
    return out


def _channels(v):
    out = []
    for i, c in enumerate(_list_of_dicts(v, "channels")):
        where = "channels[%d]" % i
        name = c.get("name", "ch%d" % i)
        if not isinstance(name, str) or not name or len(name) > 32:
            raise ValueError("%s.name: %r, expected text of 1..32 characters" % (where, name))
        out.append(
            {
                "name": name,
                "l_nh": _tank(c, "l_nh", where),
                "c_tank_ff": _tank(c, "c_tank_ff", where),
            }
        )
    return out


def _tank(c, name, where):
    default, lo, hi = K.TANK[name]
    return _int(c.get(name, default), lo, hi, where + "." + name)


def _params(v):
    import standstill

    if not isinstance(v, dict):
        raise ValueError("params: expected an object")
    for name in v:
        if name not in standstill.PARAMS:
            raise ValueError("params.%s: unknown parameter" % name)
        lo, hi = standstill.PARAMS[name][1], standstill.PARAMS[name][2]
        _int(v[name], lo, hi, "params." + name)
    return dict(v)


_SCALARS = {
    "board": lambda v: v if isinstance(v, str) and 0 < len(v) <= 32 else _bad("board", v, "text"),
    "period_us": lambda v: _int(v, K.PARAMS["period_us"][1], K.PARAMS["period_us"][2], "period_us"),
    "contact_pin": lambda v: v if v is None else _int(v, 0, 255, "contact_pin"),
    "contact_active_high": lambda v: (
        v if isinstance(v, bool) else _bad("contact_active_high", v, "true/false")
    ),
    "watchdog_ms": lambda v: _int(v, 0, 8388, "watchdog_ms"),
}


def _bad(name, v, what):
    raise ValueError("%s: %r, expected %s" % (name, v, what))


def validate(obj):
    """(config, errors): every bad field replaced by its default and named in errors."""
    config = defaults()
    errors = []
    if not isinstance(obj, dict):
        return config, ["file: expected a JSON object"]
    checks = {"buses": _buses, "chips": _chips, "channels": _channels, "params": _params}
    for name in obj:
        if name not in config:
            errors.append("%s: unknown field" % name)
            continue
        check = checks.get(name) or _SCALARS[name]
        try:
            config[name] = check(obj[name])
        except ValueError as e:
            errors.append(str(e))
    n_chip_channels = sum(c["channels"] for c in config["chips"])
    if len(config["channels"]) != n_chip_channels:
        errors.append(
            "channels: %d entries for %d chip channels" % (len(config["channels"]), n_chip_channels)
        )
        d = defaults()
        config["chips"], config["channels"] = d["chips"], d["channels"]
    n_buses = len(config["buses"])
    for i, c in enumerate(config["chips"]):
        if c["bus"] >= n_buses:
            errors.append("chips[%d].bus: %d, only %d buses" % (i, c["bus"], n_buses))
            d = defaults()
            config["chips"], config["channels"], config["buses"] = d["chips"], d["channels"], d["buses"]
            break
    return config, errors


def load(path=PATH):
    """Read and validate the board file; a missing file means defaults, no error."""
    try:
        with open(path) as f:
            text = f.read()
    except OSError:
        return defaults(), []
    try:
        obj = json.loads(text)
    except ValueError:
        return defaults(), ["file: %s is not valid JSON" % path]
    return validate(obj)
