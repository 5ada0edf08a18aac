"""Scenarios and problems (layer 4): what an analysis is run on.

YAML scenarios, the analysis problem every worker gets, the per-worker scenario cache
and executors, and what the analysis sees of a robot.
"""
