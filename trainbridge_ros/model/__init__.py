"""The physics model layer: numpy and scipy only, no ROS imports (DESIGN.md layers)."""
