"""Install bistable_sim as an ament_python package (colcon) or with pip (editable)."""

from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "bistable_sim"
HERE = Path(__file__).parent

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=[PACKAGE, f"{PACKAGE}.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", [str(p.relative_to(HERE)) for p in sorted((HERE / "config").glob("*.yaml"))]),
        (f"share/{PACKAGE}/msg_schemas", [str(p.relative_to(HERE)) for p in sorted((HERE / "msg_schemas" / "msg").glob("*.msg"))]),
    ],
    install_requires=["numpy", "scipy", "mcap", "mcap-ros2-support", "rosbags", "matplotlib", "PyYAML", "zstandard"],
    zip_safe=True,
    maintainer="bistable_sim developers",
    maintainer_email="bistable-sim@example.org",
    description="Friction-induced stick-slip vibration of a bi-stable compliant mechanism over ROS 2.",
    license="Apache-2.0",
    python_requires=">=3.11",
    entry_points={
        "console_scripts": [
            "sim_node = bistable_sim.cli.console:sim_node",
            "send_command = bistable_sim.cli.console:send_command",
            "bistable_model = bistable_sim.cli.console:bistable_model",
            "analyze_bag = bistable_sim.cli.console:analyze_bag",
            "recover_bag = bistable_sim.cli.console:recover_bag",
            "reproduce_paper = bistable_sim.cli.console:reproduce_paper",
            "run_scenario = bistable_sim.cli.console:run_scenario",
            "bistable_atlas = bistable_sim.cli.console:bistable_atlas",
        ],
    },
)
