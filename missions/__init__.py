"""Missions in the terms of mission tools: survey areas, geodesy, and the file writers.

- :mod:`missions.survey`: lawnmower surveys and the paper's Section 6 mission.
- :mod:`missions.geodesy`: WGS-84 latitude and longitude against local NED.
- :mod:`missions.exports`: file writers of sampled trajectories (they know no HTTP;
  :mod:`service` routes to them).
"""
