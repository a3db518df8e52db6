# Command from the execution level to the truck's powertrain.
std_msgs/Header header        # stamp: the state time this command answers
float64 engine_torque         # [N m] engine torque request (negative = engine brake)
uint8 gear                    # requested gear 1..10
float64 brake_force           # [N] service-brake force at the wheels, >= 0
float64 axle_torque_demand    # [N m] controller output before allocation to engine and brakes
string controller             # "asmc" | "benchmark" | "fallback"
bool fallback                 # true while the desired state is stale and the safe deceleration is active
