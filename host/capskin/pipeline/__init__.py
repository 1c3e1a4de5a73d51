"""From device frames (or pF rows) and joints to decisions: one policy for every path.

`policy` is the host's side of a board (flags to DeviceResult, Fusion set-up, the requests to the
board), `decisions` builds the one decision record, `live` is the daemon's and MCAP replay's
Pipeline, `offline` the in-process board plus host of CSV/bag replay and the scorer.
"""
