"""Kinematic motion planning from decoupling vector fields (surveys: :mod:`missions.survey`).

- :mod:`planning.timescaling`: rest-to-rest cubic and quintic profiles, least durations.
- :mod:`planning.controls`: open-loop controls (Bullo and Lewis Thm 13.5) as piecewise
  polynomials.
- :mod:`planning.planner`: :func:`~planning.planner.plan_motion`, the search over
  concatenations of kinematic motions and the simulation check.
"""
