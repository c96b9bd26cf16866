"""The ROS executables (setup.py console_scripts, `ros2 run trainbridge_ros NAME`): each imports its node
module with Ctrl-C held (held_interrupts.py), then runs the module's main.

A console script imports its module before it calls anything: a Ctrl-C in the one or two seconds of rclpy's,
numpy's and scipy's imports printed a 40-line KeyboardInterrupt traceback and died of SIGINT (12 of 16 tries
on `sim_node` at random moments of its start). Held, it stops the executable with exit 130 once the imports are
done. This module imports only what that needs, so the hold starts within Python's own start-up.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

from .held_interrupts import held_interrupts
from .tools.exit_codes import ExitCode


def node_entry(module: str) -> Callable[[], int]:
    """The entry point of the executable that runs trainbridge_ros.nodes.<module>:main."""

    def entry() -> int:
        try:
            with held_interrupts():
                main = importlib.import_module(f"{__package__}.nodes.{module}").main
        except KeyboardInterrupt:
            return ExitCode.INTERRUPTED
        return int(main())

    entry.__name__ = module
    return entry


sim_node = node_entry("sim_node")
bridge_node = node_entry("bridge_node")
vehicle_node = node_entry("vehicle_node")
strain_gauge_node = node_entry("strain_gauge_node")
monitor_node = node_entry("monitor_node")
replay_node = node_entry("replay_node")
identify_node = node_entry("identify_node")
