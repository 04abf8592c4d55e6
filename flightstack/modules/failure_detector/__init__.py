"""Failure detector module: rotor effectiveness and attitude failure from IMU and motor commands."""
