"""KML (OGC 2.2) of a route (``path.kml``).

One ``Placemark`` with a ``LineString`` of the waypoints (``lon,lat,alt``) and its
altitude mode: in depth mode ``absolute`` with the altitude ``-depth`` (KML's absolute
altitudes are above sea level, so a depth is a negative altitude); in altitude mode
Google's extension ``gx:altitudeMode`` ``relativeToSeaFloor`` with the altitude above
the sea floor.  The start and the end are ``Point`` placemarks; the route's notes are
the description.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

from missions.route import Route

KML_NS = "http://www.opengis.net/kml/2.2"
GX_NS = "http://www.google.com/kml/ext/2.2"


def _altitude_mode(parent: ET.Element, route: Route) -> None:
    if route.altitude_m is None:
        ET.SubElement(parent, f"{{{KML_NS}}}altitudeMode").text = "absolute"
    else:
        ET.SubElement(parent, f"{{{GX_NS}}}altitudeMode").text = "relativeToSeaFloor"


def path_kml(route: Route) -> str:
    """The KML document (text)."""
    ET.register_namespace("", KML_NS)
    ET.register_namespace("gx", GX_NS)
    geo = route.geodetic
    z = -geo[:, 2] if route.altitude_m is None else route.altitude_m
    coords = [f"{lon:.9f},{lat:.9f},{alt:.3f}" for (lat, lon, _), alt in zip(geo, z, strict=True)]
    kml = ET.Element(f"{{{KML_NS}}}kml")
    doc = ET.SubElement(kml, f"{{{KML_NS}}}Document")
    ET.SubElement(doc, f"{{{KML_NS}}}name").text = route.name
    ET.SubElement(doc, f"{{{KML_NS}}}description").text = "\n".join(route.notes)
    path = ET.SubElement(doc, f"{{{KML_NS}}}Placemark")
    ET.SubElement(path, f"{{{KML_NS}}}name").text = "path"
    line = ET.SubElement(path, f"{{{KML_NS}}}LineString")
    _altitude_mode(line, route)
    ET.SubElement(line, f"{{{KML_NS}}}coordinates").text = " ".join(coords)
    for name, c in (("start", coords[0]), ("end", coords[-1])):
        mark = ET.SubElement(doc, f"{{{KML_NS}}}Placemark")
        ET.SubElement(mark, f"{{{KML_NS}}}name").text = name
        point = ET.SubElement(mark, f"{{{KML_NS}}}Point")
        _altitude_mode(point, route)
        ET.SubElement(point, f"{{{KML_NS}}}coordinates").text = c
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(kml, encoding="unicode")
