"""Measured strain: import from data-acquisition text, bag I/O, comparison with the twin (no rclpy)."""
