"""Vehicle and driver models shared by the truck software and the simulator (no rclpy)."""
