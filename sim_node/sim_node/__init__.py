"""sim_node: the simulated world."""
