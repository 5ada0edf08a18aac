"""Capacity (layer 3): the MLCC and what binds it.

The repeated line search and the MLCC (Section 3.3, Eqs. 15-16), the breakdown by family,
payload vs duration, time-optimal timing, and the reference formulation.
"""
