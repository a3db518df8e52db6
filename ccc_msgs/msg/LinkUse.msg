# One term of the CCC law (2.12) as the planner used it in this step.
uint32 source_id         # BSM temporary id of vehicle j (the radar link uses the predecessor's id or 0)
bool radar               # true for the link to the vehicle right ahead, measured by radar
uint8 link_length        # i - j: number of vehicles from j to the truck
float64 alpha            # [1/s]
float64 beta             # [1/s]
float64 delay            # [s] information delay xi_i,j the law evaluates the link at
float64 data_age         # [s] age of the newest sample of this source at this step, -1 = no data yet
float64 delay_excess     # [s] how much older than xi the data it needed was missing (0 = none)
bool active              # false when the link is configured but has no data yet
