"""The robot (layer 1 of 8, the lowest).

Its description (URDF, DH YAML) as a Pinocchio free-flyer model, mounting on a
spacecraft, the payload fused with the last link (Eq. 5), the free-floating kinematics and
dynamics (Eqs. 1-4), poses.
"""
