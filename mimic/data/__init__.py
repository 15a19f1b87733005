"""Datasets: LeRobot v3 datasets written and read through the ``lerobot`` package."""
