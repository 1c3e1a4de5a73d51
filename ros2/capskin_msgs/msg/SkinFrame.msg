# Every sensor of one capskin board in one frame: /capskin/<robot>/<board>/frame
std_msgs/Header header   # stamp: the frame's time; frame_id: the board's name
string robot
string board
uint32 seq               # the board's frame sequence number
bool joints_stale        # joint angles too old: the pose model is paused, sensors degraded
SensorState[] sensors
