"""The commented default configuration printed by `capskin config --example` (it passes --check)."""

EXAMPLE_TOML = """\
# capskin daemon configuration (TOML). Check a file with: capskin config --check FILE
# Every key is optional unless marked "required"; unknown keys are rejected (typos).

log_level = "info"            # debug | info | warning | error

# One [[boards]] table per board (a skin may span several links). Each has its own sensors.
[[boards]]
name = "board0"
# port: a device path (/dev/ttyACM0), or any pyserial URL (socket://127.0.0.1:5000, loop://).
# Empty or "sim" = the simulated board (real firmware on MicroPython). "linux:/dev/i2c-1" (or
# "linux:/etc/capskin/capskin_board.json") = the firmware run in this process on a Linux board.
port = ""
baudrate = 115200             # ignored by USB CDC, used by real UARTs
reconnect_s = 1.0             # wait between reconnect attempts after an unplug
handshake_timeout_s = 3.0     # hello must arrive within this
# clock: "host" maps the board's time onto this PC's (a real board; joints from the robot by host
# time), "device" takes the board's own time from its first frame (the simulated board, which in
# --fast runs ahead of the wall clock). Default: "device" for the simulated board, else "host".
# clock = "host"
chips = 1                     # FDC2214 chips on the board (1..16; firmware board file `chips`):
                              # its channels are the chips' channels in order, 4 per chip

# Run-time parameters sent with set_params after the handshake (units as named; see CONTRACTS.md).
# Leave a key out to keep the board's own value.
[boards.params]
n = 100                       # standstill window, samples
alpha_ff = 500                # standstill std threshold, fF
max_offset_ff = 500           # c_max = base + this, fF
touch_offset_ff = 1000        # c_touch = base + this, fF
period_us = 10000             # sample period, us
freeze = 1                    # hold reference updates in proximity/contact
# debounce_us = 20000         # contact must persist this long (the host's contact too): 20 ms is
#                             # 3 conversions at 100 Hz, the floor at the paper's 150 ms
# debounce = 2                # ... and at least this many conversions (a one-conversion spike is none)
# hysteresis_ff = 150         # contact clears below touch - this, fF (the host's contact too)
# absorb, absorb_pct, drift_ff, report_ff, freeze_ff, stuck_timeout: see firmware/DESIGN.md

# One [[boards.sensors]] per electrode: name (required, unique over all boards), the board's
# channel (required, 0 .. 4 * chips - 1: chip 0 has 0..3, chip 1 has 4..7, ...) and the tank
# constants. A sensor on a channel the board's hello lacks refuses the board (exit 3). The board
# reports its own constants in hello; a mismatch is logged. CSV replay uses these to turn pF into
# counts. A two-chip board (8 electrodes) sets chips = 2 and adds sensors up to channel = 7.
[[boards.sensors]]
name = "s0"
channel = 0
l_nh = 18000                  # tank inductance, nH
c_tank_ff = 33000             # tank capacitor, fF
f_ref_hz = 40000000           # reference clock after the divider, Hz
fin_sel = 2                   # 2 for single-ended electrodes, 1 for differential

[[boards.sensors]]
name = "s1"
channel = 1

[[boards.sensors]]
name = "s2"
channel = 2

[[boards.sensors]]
name = "s3"
channel = 3

# Joint angles for the pose model.
[joints]
# source: none | board (angles in the board's frames) | udp (robot controller sends JSON or CBOR
# datagrams, see examples/udp_joint_sender.py) | file (CSV: t, joint_<name>) | sim (simulated arm)
# | zenoh (ROS 2 sensor_msgs/msg/JointState through rmw_zenoh or zenoh-bridge-ros2dds, see [zenoh])
source = "none"
names = ["j1", "j2"]          # the model's joints, in order
max_age_s = 0.1               # joints older than this (or missing) pause the model, outputs degraded
udp_host = "127.0.0.1"        # where the UDP joint listener binds
udp_port = 9871
file = ""                     # CSV file when source = "file"
# range_rad = [[-2.9, 2.9]]     # [lo, hi] per joint: the arm's working range (the pose polynomial is
                              # scaled to it; default -pi..pi). Measured: a 2-joint sweep of +-0.5 rad
                              # fits far better with it (README), but more poses read as "learning".

[joints.zenoh]                # source = "zenoh": joints matched by name (JointState.name, [joints.map])
topic = "/joint_states"
type_hash = "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"  # JointState (Jazzy+)

# Optional mapping from the source's field names: model joint = scale * field + offset_rad.
[joints.map.j1]
from = "j1"
scale = 1.0
offset_rad = 0.0

# Host thresholds for the pose model and fusion (numbers, passed by name to capskin.model).
# Contact debounce/hysteresis follow the board's parameters in force unless set here.
[model]
# gamma_s = 7.5               # arbitration score in seconds (paper: 50 samples at 0.15 s); the
# epsilon_s = 1.5             # board's period_us converts them to samples
# prox_debounce = 2           # reported proximity = min of the last N samples (1 = off): a one-
                              # conversion spike is no alarm; also without joints (device path)
# state_file = "/var/lib/capskin/model.npz"  # the learnt pose models kept across restarts
# save_interval_s = 60.0      # saved this often and at shutdown (0: at shutdown only)

[outputs]
status = true                 # live status line on stderr (frames/s, drops, CRC errors, states)

[outputs.record]
path = ""                     # FILE.mcap to record to ("" = off; --record overrides)
flush_s = 1.0                 # longest time data sits in memory; after kill -9 the file is
                              # readable up to the last flush
chunk_kb = 256                # MCAP chunk size before compression
rotate_mb = 0                 # start a new file after this size (0 = never)
rotate_s = 0                  # start a new file after this time (0 = never)

[outputs.foxglove]            # Foxglove / Lichtblick: open connection ws://127.0.0.1:8765
enabled = false
host = "127.0.0.1"
port = 8765

[outputs.udp]                 # PlotJuggler UDP server: port 9870, protocol json or cbor,
enabled = false               # "use field as timestamp" = timestamp
host = "127.0.0.1"
port = 9870
encoding = "json"             # json | cbor

[outputs.jsonl]               # one JSON object per frame on stdout
enabled = false

[outputs.zenoh]               # capskin/<robot>/<board>/{decisions,device,link} for `capskin watch`
enabled = false
robot = "robot"               # one name per arm on a shared Zenoh network
ros2 = true                   # also ROS 2 topics (DiagnosticArray, Float32, Bool, capskin_msgs/SkinFrame)
per_sensor = true             # the per-sensor Float32/Bool topics (40 % of the ROS 2 cost at 64 sensors)

# The Zenoh session (joints.source = "zenoh", [outputs.zenoh]). Loopback unless configured.
[zenoh]
mode = "peer"                 # peer | client
listen = ["tcp/127.0.0.1:0"]  # an ephemeral port on loopback
connect = ["tcp/127.0.0.1:7447"]  # a zenohd router on this PC (rmw_zenoh's default); retried
multicast_scouting = false
# config_file = "zenoh.json5" # Zenoh's own configuration (TLS, access control), used whole instead
layout = "rmw_zenoh"          # rmw_zenoh: <domain>/<topic>/<type>/<hash> | bridge: zenoh-bridge-ros2dds
domain = 0                    # ROS_DOMAIN_ID

# `capskin replay` of ROS 1 (.bag) and ROS 2 (directory, .mcap, .db3) bags recorded by others.
[bag]
capacitance_topic = ""        # e.g. "/skin/raw": a *MultiArray, one value per sensor in config order
capacitance_unit = "pf"       # pf | counts (raw FDC2214 counts, converted with the tank constants)
capacitance_scale = 1.0       # value * scale first (e.g. 0.001 for fF)
joint_topic = ""              # e.g. "/joint_states" (sensor_msgs/JointState) or "/tf"
joint_kind = "joint_state"    # joint_state (names through [joints.map]) | tf (tf2_msgs/TFMessage)
tf_axis = [0.0, 0.0, 1.0]     # tf: each joint is its frame's rotation about this axis
[bag.tf_frames]               # tf: joint name = "child_frame_id"
# j1 = "link1"
"""
