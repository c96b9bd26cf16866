"""ament_python package definition (also pip-installable into a plain venv)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "trainbridge_ros"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "benchmarks"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", sorted(glob("config/*.yaml"))),
        (f"share/{PACKAGE}/launch", sorted(glob("launch/*.launch.py"))),
        (f"share/{PACKAGE}/config/trains", sorted(glob("config/trains/*.yaml"))),
        (f"share/{PACKAGE}/docs", sorted(glob("docs/*.md"))),
    ],
    python_requires=">=3.10",
    install_requires=["numpy", "scipy", "pyyaml", "matplotlib", "numba", "rosbags", "dask[distributed]",
                      "threadpoolctl"],
    zip_safe=True,
    maintainer="trainbridge_ros maintainers",
    maintainer_email="maintainers@trainbridge-ros.invalid",
    description="Digital twin of the vertical dynamic interaction of trains, track and rail steel bridges.",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "trainbridge = trainbridge_ros.tools.cli:main",
            "sweep = trainbridge_ros.tools.cli:sweep",  # deprecated names: one release, then removed
            "report = trainbridge_ros.tools.cli:report",
            "study = trainbridge_ros.tools.cli:study",
            "sim_node = trainbridge_ros.entry_points:sim_node",
            "bridge_node = trainbridge_ros.entry_points:bridge_node",
            "vehicle_node = trainbridge_ros.entry_points:vehicle_node",
            "strain_gauge_node = trainbridge_ros.entry_points:strain_gauge_node",
            "monitor_node = trainbridge_ros.entry_points:monitor_node",
            "replay_node = trainbridge_ros.entry_points:replay_node",
            "import_strain = trainbridge_ros.tools.cli:import_strain",
            "compare = trainbridge_ros.tools.cli:compare",
            "identify_node = trainbridge_ros.entry_points:identify_node",
        ],
    },
)
