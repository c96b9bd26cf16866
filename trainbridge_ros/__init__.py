"""trainbridge_ros: train–track–bridge vertical dynamics digital twin."""
