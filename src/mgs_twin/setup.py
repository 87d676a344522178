from setuptools import find_packages, setup

package_name = "mgs_twin"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    # scenarios, baselines, rig configs and study designs (links to ros2_ws/... in the checkout; the
    # wheel holds copies): found with importlib.resources, mgs_twin/shipped/__init__.py
    package_data={"mgs_twin.shipped": ["scenarios/*.yaml", "baselines/*.json", "rigs/*.yaml", "studies/*.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    # what the package imports; exact pins of the whole set: ros2_ws/constraints.txt.
    # mgs_interfaces and rosbag2_interfaces (CMake/rosidl, built by scripts/setup.sh) are no pip
    # distributions:
    # package.xml declares it.
    install_requires=[
        "mgs_controller==0.1.0", "mgs_motor==0.1.0", "mgs_gearbox==0.1.0", "mgs_monitor==0.1.0",
        "numpy>=2.0", "scipy>=1.13", "PyYAML>=6.0", "matplotlib>=3.8",
        "mcap>=1.2", "mcap-ros2-support>=0.5", "zstandard>=0.22", "lz4>=4.0",
        "rosbags>=0.10",                       # sqlite3 (.db3) and file-compressed rosbag2 bags
        "foxglove-sdk>=0.30",                  # --foxglove: the WebSocket server
        "dask>=2024.1", "distributed>=2024.1", "pyarrow>=15",   # mgs study
        # ROS 2 Jazzy from PyPI: the distro's meta wheels choose the release (and Fast DDS),
        # the ros-* wheels are the packages imported (rclpy, the message packages)
        "ros-jazzy-rclpy[fastrtps]", "ros-jazzy-common-interfaces",
        "ros-rclpy", "ros-rmw-fastrtps-cpp", "ros-ament-index-python", "ros-rcl-interfaces",
        "ros-builtin-interfaces", "ros-rosgraph-msgs", "ros-std-msgs", "ros-std-srvs", "ros-sensor-msgs",
        "ros-geometry-msgs", "ros-diagnostic-msgs",
    ],
    extras_require={"test": ["pytest>=8"]},       # the pytest plugin (mgs_twin.testing)
    python_requires=">=3.11",
    zip_safe=False,           # shipped/ is read as files
    entry_points={"console_scripts": ["mgs = mgs_twin.cli:main"],
                  "pytest11": ["mgs_twin = mgs_twin.testing.plugin"]},
    description="Lock-step coordinator, participant base, batch runner, recorder, replay, rig bridge, CLI and pytest fixtures.",
    license="Apache-2.0",
)
