"""File writers of a sampled trajectory (:class:`~missions.exports.table.TrajectoryTable`).

- :mod:`missions.exports.csv_tables`: controls and samples as CSV.
- :mod:`missions.exports.figure`: the paper-style figure as PNG.
- :mod:`missions.exports.geojson_path`: the path as GeoJSON on WGS 84.
"""
