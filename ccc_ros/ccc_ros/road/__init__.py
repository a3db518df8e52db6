"""Road geometry: GNSS (WGS84) -> local ENU -> along-road coordinate (see :mod:`ccc_ros.road.coordinate`)."""
from .coordinate import AlongRoadTracker, GapEstimate, LocalFrame, Trail, heading_deg  # noqa: F401

__all__ = ["AlongRoadTracker", "GapEstimate", "LocalFrame", "Trail", "heading_deg"]
