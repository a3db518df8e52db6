# SAE J2735 Basic Safety Message, core data (part I), in SI units, as delivered by the local V2V radio.
std_msgs/Header header                   # stamp: reception time at the local radio; frame_id: the receiver
builtin_interfaces/Time generation_time  # sender's generation time (sec_mark is its milliseconds in the minute)
uint32 temporary_id      # J2735 TemporaryID of the sender (4 octets)
uint8 msg_count          # [0, 127], +1 per message of this sender, wraps to 0
uint16 sec_mark          # [ms] within the UTC minute, 0..59999; 65535 = unavailable
float64 latitude         # [deg] WGS84, NaN if unavailable
float64 longitude        # [deg] WGS84, NaN if unavailable
float64 elevation        # [m] above the WGS84 ellipsoid, NaN if unavailable
float64 speed            # [m/s] >= 0
float64 heading          # [deg] clockwise from true north, [0, 360)
float64 accel_long       # [m/s^2] longitudinal acceleration, + forward
float64 yaw_rate         # [deg/s] + clockwise seen from above
float64 length           # [m] vehicle length
float64 width            # [m] vehicle width
uint8 brake_status       # J2735 BrakeAppliedStatus bits (0 = no wheel brake applied)
float64 road_position    # [m] along-road position in the road frame (front bumper in the sim; the GNSS antenna for imported OpenACC/SPMD logs); NaN when unknown
uint8[] certificate      # sender's X.509 certificate (DER) issued by the trusted CA; empty when unsigned
uint8[] signature        # ECDSA P-256/SHA-256 signature (DER) over the core fields above; empty when unsigned
