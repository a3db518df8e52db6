# Radar measurement of the vehicle right ahead.
std_msgs/Header header   # stamp: measurement time; frame_id: the sensor
float64 range            # [m] bumper-to-bumper distance to the vehicle ahead
float64 range_rate       # [m/s] d(range)/dt = v_ahead - v_own
bool valid               # false when nothing is tracked (range and range_rate are then NaN)
