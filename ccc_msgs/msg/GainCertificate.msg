# The runtime certificate of the gains the truck's planner uses now (ccc_ros.planning.gain_schedule.Certificate),
# once a second on planning/certificate. NaN where a value does not exist (no design: configured or
# predecessor-only gains).
std_msgs/Header header
string state                  # certified | unverified | uncertified
bool plant_stable             # the design's plant stability (Theorem 3) over the model's uncertainty set
bool string_stable            # head-to-tail string stability (peak of |Gamma(jw)| <= 1) over that set
float64 peak_gain             # peak of |Gamma(jw)| over omega and the uncertainty set
float64 peak_omega            # [rad/s] where it is
float64 delay_margin_s        # [s] extra delay on every link the design stays plant stable with
float64 margin                # string-stability margin (> 0: string stable by that much)
string model                  # the model of the vehicles in between the design assumed
float64 model_error           # [m/s] the identifier's prediction RMS for the linked senders lately; NaN: none
float64 age_s                 # [s] since the design in use was made
uint8[] link_length           # the design's links: link length n, delay [s], BSM sender (-1: radar)
float64[] link_delay_s
int64[] link_sender
uint8[] gain_link_length      # the designed gains per link length
float64[] gain_alpha
float64[] gain_beta
string[] reasons              # why not certified
