"""moto_vib_ros: 9-DOF motorcycle-rider vibration model, live node and offline analysis."""

__version__ = "0.1.0"
