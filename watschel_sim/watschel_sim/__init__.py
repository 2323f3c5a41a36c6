"""Watschel's digital twin: URDF/MJCF generation (description, model), the headless Twin, rendering, ROS node."""
