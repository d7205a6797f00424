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
            "sim_node = bistable_sim.ros.sim_node:main",
            "send_command = bistable_sim.ros.send_command:main",
            "bistable_model = bistable_sim.cli.model:main",
            "analyze_bag = bistable_sim.cli.analyze_bag:main",
            "recover_bag = bistable_sim.cli.recover_bag:main",
            "reproduce_paper = bistable_sim.cli.reproduce_paper:main",
            "run_scenario = bistable_sim.cli.run_scenario:main",
        ],
    },
)
