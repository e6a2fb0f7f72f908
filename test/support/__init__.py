"""Test support: the SYNTHETIC plants, untuned-case helpers and ROS/Foxglove helpers the tests share (no tests)."""
