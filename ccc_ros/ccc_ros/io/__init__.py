"""ROS-free readers for real V2V / platoon logs (UMTRI SPMD BSM CSV, OpenACC CSV, ccc road-experiment .mat).

They return plain records (:mod:`ccc_ros.io.records`); turning them into ROS messages and bags is the bag module's job.

* :func:`read_spmd` (``ccc_ros.io.spmd``): SPMD BSM CSV -> ``(list[BsmRecord], SpmdStats)``.
* :func:`read_openacc` / :func:`openacc_case` (``ccc_ros.io.openacc``): OpenACC CSV -> per-vehicle arrays / a
  :class:`Case` (ego records, radar records, BSM records) for observer K.
* :func:`read_road_experiment` / :func:`road_experiment_case` (``ccc_ros.io.road_experiment``): the .mat files.
"""
from .openacc import OpenAccFile, openacc_case, read_openacc  # noqa: F401
from .records import (DEFAULT_LENGTH_M, DEFAULT_WIDTH_M, BsmRecord, Case, DataError, EgoRecord,  # noqa: F401
                      RadarRecord)
from .road_experiment import RoadExperimentFile, read_road_experiment, road_experiment_case  # noqa: F401
from .spmd import SpmdStats, gentime_to_unix, read_spmd  # noqa: F401

__all__ = ["BsmRecord", "EgoRecord", "RadarRecord", "Case", "DataError", "DEFAULT_LENGTH_M", "DEFAULT_WIDTH_M",
           "read_spmd", "SpmdStats", "gentime_to_unix", "read_openacc", "openacc_case", "OpenAccFile",
           "read_road_experiment", "road_experiment_case", "RoadExperimentFile"]
