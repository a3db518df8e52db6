# Desired state x_d of the truck from the planning level: the integral (2.2) of the CCC law (2.12).
std_msgs/Header header        # stamp: the state time this step answers
float64 position              # [m] s_d, along-road
float64 speed                 # [m/s] v_d
float64 acceleration          # [m/s^2] a_d = u_d of (2.12) on the desired state
float64 accel_law_actual      # [m/s^2] (2.12) evaluated on the measured state (the u of the benchmark (4.6))
float64 desired_gap           # [m] gap to the vehicle ahead implied by the desired position, -1 without radar
LinkUse[] links
