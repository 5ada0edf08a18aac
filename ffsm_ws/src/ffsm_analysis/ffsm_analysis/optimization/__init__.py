"""Optimization (layer 5) of the initial configuration and of the path.

PSO (Eq. 25) over the initial configuration (Section 4), and the maximum-payload
trajectory between two poses.
"""
