"""ccc_studies: the studies, reports and the in-process harness (world + truck software), apart from the
algorithms of ccc_ros and the world of sim_node."""
