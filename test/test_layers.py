"""The model layer imports no rclpy (DESIGN.md layers)."""

import pathlib
import subprocess
import sys


def test_model_layer_has_no_ros_import():
    src = pathlib.Path(__file__).resolve().parents[1] / "trainbridge_ros" / "model"
    for f in src.glob("*.py"):
        assert "rclpy" not in f.read_text(), f
    code = "import sys, trainbridge_ros.api; assert 'rclpy' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)
