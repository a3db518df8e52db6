# SAE J2735 Basic Safety Message, core data (part I) and part II path history / path prediction / vehicle
# data, in SI units, as delivered by the local V2V radio. Each field notes its J2735 element, scale and the J2735
# "unavailable" value; a float that is unavailable is NaN, an enumeration keeps J2735's own code (docs/bsm.md).
std_msgs/Header header                   # stamp: reception time at the local radio; frame_id: the receiver
builtin_interfaces/Time generation_time  # sender's generation time (sec_mark is its milliseconds in the minute)
uint32 temporary_id      # J2735 TemporaryID of the sender (4 octets)
uint8 msg_count          # [0, 127], +1 per message of this sender, wraps to 0
uint16 sec_mark          # [ms] within the UTC minute, 0..59999; 65535 = unavailable
float64 latitude         # [deg] WGS84, NaN if unavailable
float64 longitude        # [deg] WGS84, NaN if unavailable
float64 elevation        # [m] above the WGS84 ellipsoid, NaN if unavailable
float64 speed            # [m/s] >= 0 (J2735 Speed: 0.02 m/s, 0..8190; 8191 = unavailable -> NaN)
float64 heading          # [deg] clockwise from true north, [0, 360) (J2735 Heading: 0.0125 deg; 28800 = unavailable -> NaN)
float64 accel_long       # [m/s^2] longitudinal acceleration, + forward (J2735 Acceleration: 0.01 m/s^2, +-2000; 2001 = unavailable -> NaN)
float64 yaw_rate         # [deg/s] + clockwise seen from above (J2735 YawRate: 0.01 deg/s, +-32767; no unavailable code, NaN here when unknown)
float64 length           # [m] vehicle length
float64 width            # [m] vehicle width
uint8 brake_status       # J2735 BrakeAppliedStatus wheel bits: 0x01 left front, 0x02 left rear, 0x04 right front, 0x08 right rear (0 = no wheel brake applied), 0x10 = unavailable
float64 road_position    # [m] along-road position in the road frame (front bumper in the sim; the GNSS antenna for imported OpenACC/SPMD logs); NaN when unknown
# ---- part I, BSMcoreData, continued ----
float64 semi_major_accuracy     # [m] 1-sigma semi-major axis of the position error ellipse (J2735 SemiMajorAxisAccuracy: 0.05 m, 0..254 (254 = 12.7 m or more); 255 = unavailable -> NaN)
float64 semi_minor_accuracy     # [m] 1-sigma semi-minor axis (J2735 SemiMinorAxisAccuracy, as above)
float64 semi_major_orientation  # [deg] of the semi-major axis, clockwise from true north, [0, 360) (J2735 SemiMajorAxisOrientation: 360/65535 deg, 0..65534; 65535 = unavailable -> NaN)
uint8 transmission_state        # J2735 TransmissionState: 0 neutral, 1 park, 2 forward gears, 3 reverse gears, 7 = unavailable
float64 steering_wheel_angle    # [deg] + clockwise (to the right) (J2735 SteeringWheelAngle: 1.5 deg, -126..126 (+-189 deg or more); 127 = unavailable -> NaN)
float64 accel_lat               # [m/s^2] lateral acceleration, + to the right (J2735 Acceleration: 0.01 m/s^2, +-2000; 2001 = unavailable -> NaN)
float64 accel_vert              # [m/s^2] vertical acceleration, + up, as an accelerometer reads it: gravity included (+9.81 at rest on level ground, as SPMD's Az logs it) (J2735 VerticalAcceleration: 0.02 g, -126..127; -127 = unavailable -> NaN)
uint8 traction_control          # J2735 TractionControlStatus: 0 = unavailable, 1 off, 2 on (not engaged), 3 engaged
uint8 abs_status                # J2735 AntiLockBrakeStatus: 0 = unavailable, 1 off, 2 on (not engaged), 3 engaged
uint8 stability_control         # J2735 StabilityControlStatus: 0 = unavailable, 1 off, 2 on (not engaged), 3 engaged
uint8 brake_boost               # J2735 BrakeBoostApplied: 0 = unavailable, 1 off, 2 on
uint8 auxiliary_brakes          # J2735 AuxiliaryBrakeStatus (engine brake, retarder): 0 = unavailable, 1 off, 2 on
# ---- part II (optional): VehicleSafetyExtensions and SupplementalVehicleExtensions ----
PathHistoryPoint[] path_history # J2735 PathHistory crumbs, newest first; empty = no path history sent
int32 path_history_count        # points in the sender's path history: len(path_history) when the points are here, the logged count when only that is known (SPMD PathCount); -1 = unavailable
float64 radius_of_curvature     # [m] predicted path radius, + curving right (J2735 RadiusOfCurvature: 0.1 m, +-32767; 3276.7 m (code 32767) = straight); NaN = no path prediction sent
float64 path_confidence         # [%] 0..100, confidence of the path prediction (J2735 Confidence: 0.5 %, 0..200); NaN = unavailable
uint8 vehicle_class             # J2735 BasicVehicleClass: 0 = unknown/unavailable, 10 passenger vehicle, 25 truck (type unknown)
float64 mass                    # [kg] (J2735 VehicleMass: 50 kg steps to 4000 kg, 500 kg to 64000 kg, 2000 kg to 170000 kg; 255 = unavailable -> NaN)
float64 height                  # [m] (J2735 VehicleHeight: 0.05 m, 0..127; no unavailable code, NaN here when unknown)
uint8[] certificate      # sender's X.509 certificate (DER) issued by the trusted CA; empty when unsigned
uint8[] signature        # ECDSA P-256/SHA-256 signature (DER) over the fields above (ccc_ros/security/signing.py bsm_payload); empty when unsigned
