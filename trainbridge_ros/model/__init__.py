"""The physics model layer: numpy/scipy only, no rclpy."""
