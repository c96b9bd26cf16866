"""Launch the twin: `ros2 launch trainbridge_ros twin.launch.py speed_kmh:=250.0 namespace:=twin_a`.

mode:=one_process starts sim_node alone (it hosts every participant); mode:=multi_process starts sim_node
and each participant as its own process, managed by launch (sim_node then runs with sim.mode external
and waits for their handshake). Every node gets the same parameters, so the scenario is one for all;
sim_node checks that at the handshake. The launch ends when every node has finished, or at once when sim_node fails.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = "trainbridge_ros"
SIM = "sim_node"
PARTICIPANTS = ("bridge_node", "vehicle_node", "strain_gauge_node", "monitor_node")
SIM_MODE = {"one_process": "one_process", "multi_process": "external"}  # launch mode -> sim.mode
ARGUMENTS = {  # name: (default, description)
    "scenario_file": ("single_span", "shipped scenario name or path of a scenario file"),
    "params_file": ("", "ROS params file for every node (keys scoped /** or per node); empty: none"),
    "speed_kmh": ("", "train speed [km/h], e.g. 250.0; empty: the scenario's"),
    "namespace": ("", "namespace of the whole twin, e.g. twin_a; empty: none"),
    "mode": ("one_process", "one_process or multi_process"),
    "bag_dir": ("", "folder for the run's bag; empty: the scenario's monitor.bag_dir"),
    "real_time_factor": ("", "pace: 1.0 = wall clock, 0 = as fast as possible; empty: the scenario's"),
    "clock_topic": ("/clock", "the sim clock's topic, e.g. /twin_a/clock so two twins on one domain keep "
                    "their sim times apart (give a tool following the twin the same remap)"),
}
PARAMETERS = {  # launch argument -> node parameter it sets (when not empty)
    "scenario_file": "scenario_file",
    "speed_kmh": "train.speed_kmh",
    "bag_dir": "monitor.bag_dir",
    "real_time_factor": "sim.real_time_factor",
}
FLOATS = ("speed_kmh", "real_time_factor")


def stop_on_failure(event, context) -> list:
    """sim_node failed: stop the participants (after a good run they finish by themselves)."""
    return [Shutdown(reason=f"sim_node exited with code {event.returncode}")] if event.returncode else []


def nodes(context) -> list:
    """The node actions for the resolved arguments."""
    arg = {name: LaunchConfiguration(name).perform(context) for name in ARGUMENTS}
    if arg["mode"] not in SIM_MODE:
        raise ValueError(f"twin.launch.py: mode:={arg['mode']!r}: one of {', '.join(SIM_MODE)}")
    overrides = {}
    for name, key in PARAMETERS.items():
        if arg[name]:
            try:
                overrides[key] = float(arg[name]) if name in FLOATS else arg[name]
            except ValueError:
                raise ValueError(f"twin.launch.py: {name}:={arg[name]!r}: a number") from None
    params = ([arg["params_file"]] if arg["params_file"] else []) + [overrides]
    sim_params = [*params, {"sim.mode": SIM_MODE[arg["mode"]]}]
    clock = [("/clock", arg["clock_topic"])] if arg["clock_topic"] != "/clock" else []
    actions = [Node(package=PACKAGE, executable=SIM, namespace=arg["namespace"], parameters=sim_params,
                    remappings=clock, output="screen", on_exit=stop_on_failure)]
    if arg["mode"] == "multi_process":
        actions += [Node(package=PACKAGE, executable=exe, namespace=arg["namespace"], remappings=clock,
                         parameters=[*params, {"sim.mode": "external"}], output="screen") for exe in PARTICIPANTS]
    return actions


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        *(DeclareLaunchArgument(name, default_value=default, description=doc)
          for name, (default, doc) in ARGUMENTS.items()),
        OpaqueFunction(function=nodes),
    ])
