# Perception's verdict on one broadcasting vehicle.
uint32 temporary_id           # BSM temporary id of the sender
bool causal                   # indicator R (5.12): its motion drives the vehicle right ahead
float64 lag_phase             # [s] estimated lag (argmax of P, 5.10)
float64 concentration         # C_k (5.11), 0..1
float64 discrepancy           # S_k (5.13)
uint8 link_length             # estimated number of vehicles from the sender to the truck (5.26)
bool converged                # link length held for the required time
float64[] model_a             # identified ARX denominator a_1..a_N (5.27), empty until identified
float64[] model_b             # identified ARX numerator b_1..b_N
float64 prediction_rms        # [m/s] RMS of the vehicle ahead's speed minus the model's prediction since it froze; -1 before
