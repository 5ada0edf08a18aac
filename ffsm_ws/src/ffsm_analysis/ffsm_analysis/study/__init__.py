"""Studies (layer 6): curves, sweeps, the atlas, figures and result files.

Constraint curves, configuration sweeps and inertia sensitivity (Section 5), the capacity
atlas, the figures and the writers of result files.
"""
