"""ament_python build of moto_vib_ros (also installable with pip for the PyPI ROS wheels)."""

import os
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "moto_vib_ros"
# ament_python puts console scripts in lib/moto_vib_ros (for `ros2 run`); `moto-vib` also goes to the
# prefix's bin/, on PATH after sourcing the workspace. colcon sets COLCON=1; pip writes its own bin/moto-vib.
COLCON_BIN = [("bin", ["resource/moto-vib"])] if os.environ.get("COLCON") == "1" else []

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
        (f"share/{PACKAGE}/config", [f for f in glob("config/*") if not f.endswith("references")]),
        (f"share/{PACKAGE}/config/references", glob("config/references/*")),
        *[(f"share/{PACKAGE}/{d}", glob(f"{d}/*")) for d in sorted(glob("bags/*")) if not d.endswith(".md")],
        *COLCON_BIN,
    ],
    python_requires=">=3.10",
    # zstandard and lz4 (mcap's own): recover decodes MCAP chunks itself
    install_requires=["numpy>=1.24", "scipy>=1.10", "PyYAML>=6", "matplotlib>=3.6", "rosbags>=0.10", "mcap>=1.2",
                      "tqdm>=4.60", "zstandard>=0.20", "lz4>=4", "Markdown>=3.4", "threadpoolctl>=3.1"],
    extras_require={
        "ros": [
            "ros-jazzy-rclpy[fastrtps]",
            "ros-jazzy-sensor-msgs",
            "ros-jazzy-geometry-msgs",
            "ros-jazzy-std-msgs",
            "ros-jazzy-diagnostic-msgs",
            "ros-jazzy-rosgraph-msgs",
        ],
        "data": ["pandas>=2", "pyarrow>=14"],  # export --format parquet, Ride.to_dataframe()
        "lab": ["npTDMS>=1.9", "asammdf>=8", "tables>=3.8"],  # import of TDMS, MDF and HDF5 logger files
        "foxglove": ["foxglove-sdk>=0.14"],  # the node's read-only WebSocket server (foxglove_port)
        "fleet": ["dask[distributed]>=2024.1"],  # moto-vib fleet: one Dask task per ride
        "fast": ["numba>=0.60"],  # the compiled batch-simulation engine (dynamics/compiled.py)
        "test": ["pytest>=7", "pytest-xdist>=3", "ruff>=0.5", "pandas>=2", "pyarrow>=14", "npTDMS>=1.9", "asammdf>=8",
                 "tables>=3.8", "hypothesis>=6", "dask[distributed]>=2024.1", "numba>=0.60",
                 "colcon-core>=0.15", "colcon-ros>=0.4", "foxglove-sdk>=0.14", "websockets>=12"],  # test/ros/test_packaging.py builds with colcon
    },
    zip_safe=True,
    maintainer="moto_vib_ros developers",
    maintainer_email="moto-vib@example.org",
    description="Live 9-DOF motorcycle-rider vibration model node for ROS 2 Jazzy",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "moto-vib = moto_vib_ros.cli:main",
            "moto_vib_node = moto_vib_ros.ros.entry:node_main",
        ],
    },
)
