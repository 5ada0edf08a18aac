"""Command lines (layer 7): ``ffsm_study`` (Section 5 studies), ``ffsm_atlas``."""
