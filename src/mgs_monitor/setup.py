from setuptools import find_packages, setup

package_name = "mgs_monitor"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    # what the package imports (numba: the njit kernels); exact pins: ros2_ws/constraints.txt
    install_requires=["numpy>=2.0", "scipy>=1.13"],
    python_requires=">=3.11",
    zip_safe=True,
    description="Condition monitor: spectra, TSA, vibration indicators, MCSA and diagnosis (pure) and its node.",
    license="Apache-2.0",
)
