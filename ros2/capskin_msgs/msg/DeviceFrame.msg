# One device message of a capskin board, byte-exact as received: /capskin/<board>/device
# (recordings with --profile ros2; the CBOR wire format is protocol/SPEC.md)
std_msgs/Header header   # stamp: host arrival time; frame_id: the board's name
uint8[] cbor
