"""ROS-free readers for real V2V / platoon logs (UMTRI SPMD BSM CSV, OpenACC CSV, ccc road-experiment .mat).

They return plain records (:mod:`ccc_ros.io.records`); turning them into ROS messages and bags is the bag module's job.
"""
from .records import (DEFAULT_LENGTH_M, DEFAULT_WIDTH_M, BsmRecord, Case, DataError, EgoRecord,  # noqa: F401
                      RadarRecord)

__all__ = ["BsmRecord", "EgoRecord", "RadarRecord", "Case", "DataError", "DEFAULT_LENGTH_M", "DEFAULT_WIDTH_M"]
