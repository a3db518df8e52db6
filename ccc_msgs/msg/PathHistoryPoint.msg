# SAE J2735 PathHistoryPoint (BSM part II, VehicleSafetyExtensions.pathHistory), in SI units: where the sender
# was, relative to the BSM's own position and generation time. J2735 encodings and their "unavailable" values are
# noted per field; NaN is "unavailable" here.
float64 latitude_offset    # [deg] this point minus the BSM latitude (J2735 OffsetLL-B18: 1e-7 deg, +-131071; -131072 = unavailable)
float64 longitude_offset   # [deg] this point minus the BSM longitude (OffsetLL-B18 as above)
float64 elevation_offset   # [m] this point minus the BSM elevation (J2735 VertOffset-B12: 0.1 m, +-2047; -2048 = unavailable); NaN if unavailable
float64 time_offset        # [s] > 0, how long before the BSM's generation time the sender was here (J2735 TimeOffset: 10 ms, 1..65534; 65535 = unavailable)
float64 speed              # [m/s] >= 0 at this point (J2735 Speed: 0.02 m/s; 8191 = unavailable); NaN if unavailable
float64 heading            # [deg] clockwise from true north, [0, 360) (J2735 CoarseHeading: 1.5 deg; 240 = unavailable); NaN if unavailable
