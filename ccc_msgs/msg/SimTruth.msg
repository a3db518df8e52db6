# Ground truth of the simulated world (for evaluation and plots; no truck software subscribes to it).
std_msgs/Header header
float64[] position            # [m] along-road front-bumper positions, index 0 = head
float64[] speed               # [m/s]
float64[] acceleration        # [m/s^2]
float64[] length              # [m]
int32 truck_index             # index of the CCC truck, -1 if none
float64 headwind              # [m/s] at the truck
float64 grade                 # [rad] at the truck
bool collision                # a vehicle reached the one ahead
