"""ROS-free readers for real V2V / platoon logs (UMTRI SPMD BSM CSV, OpenACC CSV, ccc road-experiment .mat).

They return plain records (:mod:`ccc_ros.io.records`); turning them into ROS messages and bags is the bag module's job.

* :func:`read_spmd` (``ccc_ros.io.spmd``): SPMD BSM CSV -> ``(list[BsmRecord], SpmdStats)``.
* :func:`read_openacc` / :func:`openacc_case` (``ccc_ros.io.openacc``): OpenACC CSV -> per-vehicle arrays / a
  :class:`Case` (ego records, radar records, BSM records) for observer K.
* :func:`read_road_experiment` / :func:`road_experiment_case` (``ccc_ros.io.road_experiment``): the .mat files.
"""
import importlib

# The readers are imported when first used: a node that needs only the validation limits (the BSM input gate)
# then does not pay for scipy.signal, which the OpenACC reader's smoothing brings (seconds of start-up on a
# loaded machine, in every node process).
_WHERE = {"OpenAccFile": "openacc", "openacc_case": "openacc", "read_openacc": "openacc",
          "DEFAULT_LENGTH_M": "records", "DEFAULT_WIDTH_M": "records", "BsmRecord": "records", "Case": "records",
          "DataError": "records", "EgoRecord": "records", "RadarRecord": "records",
          "RoadExperimentFile": "road_experiment", "read_road_experiment": "road_experiment",
          "road_experiment_case": "road_experiment",
          "SpmdStats": "spmd", "gentime_to_unix": "spmd", "read_spmd": "spmd"}

__all__ = sorted(_WHERE)


def __getattr__(name: str):
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_WHERE))
