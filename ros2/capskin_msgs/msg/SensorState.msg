# One electrode's decision in one frame (capskin decision record, docs/daemon.md).
string name           # sensor name from the capskin configuration
float32 c_pf          # electrode capacitance, pF (NaN: not measured)
float32 base_pf       # reference in use, pF (NaN: none yet)
float32 proximity     # 0 (nothing) .. 1 (contact)
bool contact
bool degraded         # broken, stale or unsure: never read as "all clear"
string mode           # device | paused | still | moving | learning | ...
uint32 flags          # device flag bits (protocol/SPEC.md)
