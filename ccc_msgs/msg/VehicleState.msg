# Own state of the truck from its onboard sensors.
std_msgs/Header header   # stamp: measurement time
float64 position         # [m] along-road position of the front bumper
float64 speed            # [m/s]
float64 acceleration     # [m/s^2]
uint8 gear               # engaged gear 1..10 (0 = neutral)
float64 engine_speed     # [rad/s]
float64 engine_torque    # [N m] delivered engine torque
float64 brake_force      # [N] delivered service-brake force at the wheels
float64 grade            # [rad] road inclination, + uphill (from the digital map)
