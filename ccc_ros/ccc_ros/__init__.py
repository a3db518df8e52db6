"""ccc_ros: Connected Cruise Control for heavy-duty trucks (algorithms, nodes, CLI)."""
