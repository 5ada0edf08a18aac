"""Motion along a task (layer 2): trajectories, tracking, constraints, the kernel.

Velocity-level tracking (Eqs. 10-13) with its modes and redundancy schemes, the constraint
families checked per sample (Eqs. 17-21), the compiled kernel, base attitude control by
wheels, the Newton-Raphson IK (Eq. 22).
"""
