"""Headless MuJoCo simulation of a Cheetah 2-like quadruped: model, lidar, bounding
controller and the autonomy loop that runs the planner on it."""
