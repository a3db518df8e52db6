"""Starting the node graph as separate OS processes (there is no ros2 launch here)."""
