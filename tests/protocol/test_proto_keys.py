"""Key-table drift: generated firmware/keys.py, host enums and the CDDL agree with protocol/keys.toml."""

from __future__ import annotations

import re
import subprocess
import sys
import tomllib

from capskin.paths import PROTOCOL_DIR, REPO_ROOT, import_firmware_module
from capskin.protocol import keys as host_keys
from proto_util import CDDL_PATH, fw_wire

TABLE = tomllib.loads((PROTOCOL_DIR / "keys.toml").read_text())


def test_generated_files_are_up_to_date():
    proc = subprocess.run(
        [sys.executable, str(REPO_ROOT / "tools" / "gen_keys.py"), "--check"], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr


def test_firmware_and_host_numbers_match_the_table():
    fw = import_firmware_module("keys")
    prefixes = {"message": "MSG_", "key": "K_", "param": "P_", "error": "E_", "fault_source": "SRC_"}
    prefixes |= {"fault": "FAULT_", "motion": "MOTION_", "joint_source": "JOINTS_"}
    enums = {"message": "MsgType", "key": "Key", "param": "Param", "error": "ErrorCode"}
    enums |= {"fault_source": "FaultSource", "fault": "FaultCode", "motion": "MotionMode"}
    enums |= {"joint_source": "JointSource"}
    for section, prefix in prefixes.items():
        enum = getattr(host_keys, enums[section])
        assert len(enum) == len(TABLE[section])
        for name, value in TABLE[section].items():
            number = value["key"] if isinstance(value, dict) else value
            assert getattr(fw, prefix + name.upper()) == number
            assert enum[name.upper()] == number
    for name, bit in TABLE["flag"].items():
        assert getattr(fw, name) == 1 << bit
        assert host_keys.Flag[name] == 1 << bit
    assert fw.PROTOCOL_MAJOR == host_keys.PROTOCOL_MAJOR == TABLE["protocol"]["major"]
    for i, name in enumerate(fw.PARAM_NAMES):
        assert TABLE["param"][name]["key"] == i


def test_flags_and_params_match_the_contracts():
    contracts = (REPO_ROOT / "docs" / "CONTRACTS.md").read_text()
    flags = dict(re.findall(r"^\| (\d) \| ([A-Z_]+) \|", contracts, re.M))
    assert {name: int(bit) for bit, name in flags.items()} == TABLE["flag"]
    params = re.findall(r"^\| ([a-z_]+) \| [^|]+ \| [^|]+ \| [^|]+ \|$", contracts, re.M)
    assert set(params) - {"name"} <= set(TABLE["param"])


def test_cddl_constants_match_the_table():
    text = CDDL_PATH.read_text()
    consts = {m[0]: int(m[1]) for m in re.findall(r"^([kt]-[a-z-]+) = (\d+)$", text, re.M)}
    want = {"k-" + k.replace("_", "-"): v for k, v in TABLE["key"].items()}
    want |= {"t-" + k.replace("_", "-"): v for k, v in TABLE["message"].items()}
    assert consts == want
    assert re.search(rf"^major-version = {TABLE['protocol']['major']}$", text, re.M)


def test_max_frame_follows_from_max_payload():
    p = TABLE["protocol"]
    body = p["max_payload"] + 2
    assert p["max_frame"] == body + body // 254 + 1 + 1
    assert fw_wire()._cobs_max(body) == p["max_frame"]
