# Clearly labelled VARIANT of the paper's case study with collision geometry (issue #30).
# variant_base_inertia (base inertia x100) plus a STATED spacecraft body: a 4 m cube centred on the
# base frame origin, so the arm's mount at [-0.2, 0, 2] m (Table 1's T_0) sits on its top face.
# The paper gives no body size; 4 m is the size of a large bus. The links are capsules along the
# chain (radius from mass and length, see docs/geometry.md), the clearance constraint is on with
# 5 cm: configuration B's straight line ends with the 5.8 m boom (link 3) at the cube's edge, and
# the heavier the payload the more the base turns and the closer the boom comes.
scenario: variant_clearance
inherit: variant_base_inertia.yaml
description: >-
  Paper Section 5 with the base inertia scaled by 100 and a stated 4 m cubic spacecraft body;
  clearance >= 5 cm between every non-adjacent pair of links and the body.
geometry:
  spacecraft: {box: [4.0, 4.0, 4.0]}
limits:
  clearance_min: 0.05
