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


def test_interfaces_doc_lists_every_parameter_and_topic():
    from trainbridge_ros.model.schema import SCHEMA

    doc = (pathlib.Path(__file__).resolve().parents[1] / "docs" / "interfaces.md").read_text()
    for key in SCHEMA:
        assert f"`{key}`" in doc, key
    topics_src = (pathlib.Path(__file__).resolve().parents[1] / "trainbridge_ros" / "nodes" / "topics.py").read_text()
    import re

    for topic in re.findall(r'= "(/[a-z_/]+)"', topics_src):
        assert f"`{topic}`" in doc, topic
