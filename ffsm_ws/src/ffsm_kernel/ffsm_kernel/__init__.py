"""Compiled motion kernel of ``ffsm_analysis.motion.tracking`` (issue #13).

The extension ``ffsm_kernel._ffsm_kernel`` is built by ``colcon build`` (``make build``);
``ffsm_analysis.motion.kernel`` loads it and falls back to the Python loop when it is missing.
"""
