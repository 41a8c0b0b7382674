"""Headless MuJoCo simulation of a Cheetah 2-like quadruped.

Model loading, lidar, bounding controller, and the autonomy loop that runs the
planner on it.
"""
