"""Where ccc's data files are: the scenarios and the head-vehicle profiles, and the package version.

Two layouts hold the same relative tree (``scenarios/*.yaml``, ``bags/profiles/*``), so a scenario's relative path
such as ``../bags/profiles/road_8vehicles_1_leader.csv`` resolves in both:

- a source checkout (also a ``colcon build --symlink-install``, whose modules resolve to the sources): the
  repository root, so an edited scenario takes effect without a rebuild;
- an install space (``colcon build`` without ``--symlink-install``, a binary package): ``share/ccc_ros/``, where
  ``setup.py`` installs the files, found through the ament index as ``ros2 run`` finds the executables.

Outputs never go here: commands write under the current directory (``bags/runs/...``, a study's ``--out``).
"""
from __future__ import annotations

import re
from functools import lru_cache
from pathlib import Path

PACKAGE = "ccc_ros"
# ccc_ros/ccc_ros/paths.py -> the repository root, when this module is the checkout's own file.
_CHECKOUT = Path(__file__).resolve().parents[2]


def source_checkout() -> Path | None:
    """The repository root when this module runs from a source checkout, else None."""
    if (_CHECKOUT / "scenarios" / "default.yaml").is_file() and (_CHECKOUT / PACKAGE / "package.xml").is_file():
        return _CHECKOUT
    return None


@lru_cache(maxsize=1)
def data_root() -> Path:
    """The folder holding ``scenarios/`` and ``bags/profiles/``: the checkout, else ``share/ccc_ros``."""
    root = source_checkout()
    if root is not None:
        return root
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    try:
        share = Path(get_package_share_directory(PACKAGE))
    except PackageNotFoundError:
        raise FileNotFoundError(f"package {PACKAGE!r} is not on AMENT_PREFIX_PATH and this is no source checkout: "
                                "source the install's setup.bash") from None
    if not (share / "scenarios").is_dir():
        raise FileNotFoundError(f"{share / 'scenarios'}: not installed (rebuild ccc_ros)")
    return share


def scenario(name: str) -> Path:
    """The shipped scenario ``name`` (``default`` or ``default.yaml``)."""
    return data_root() / "scenarios" / (name if name.endswith(".yaml") else f"{name}.yaml")


def package_xml() -> Path:
    """ccc_ros's package.xml: the checkout's, else the installed one (``share/ccc_ros/package.xml``)."""
    root = source_checkout()
    return root / PACKAGE / "package.xml" if root is not None else data_root() / "package.xml"


def version() -> str:
    """The package version, as package.xml declares it (setup.py carries the same number)."""
    match = re.search(r"<version>\s*([^<\s]+)\s*</version>", package_xml().read_text())
    if match is None:
        raise ValueError(f"{package_xml()}: no <version> element")
    return match.group(1)


def _shared_data_candidates(sub: str) -> list[Path]:
    """``shared/data/<sub>`` beside every folder from the checkout (or this module) and the current directory up
    to the file-system root: the shared data sit next to the checkout (``../shared/data``) or next to the folder
    holding worktrees (``../../shared/data``)."""
    starts = [source_checkout() or Path(__file__).resolve().parent, Path.cwd().resolve()]
    seen, out = set(), []
    for start in starts:
        for folder in (start, *start.parents):
            cand = folder / "shared" / "data" / sub
            if cand not in seen:
                seen.add(cand)
                out.append(cand)
    return out


def shared_data(sub: str, files: tuple[str, ...] = ()) -> Path:
    """The folder ``shared/data/<sub>`` (e.g. ``openacc``) holding every one of ``files``, found without
    environment variables by :func:`_shared_data_candidates`.

    Raises:
        FileNotFoundError: naming the files that are missing and every folder looked at.
    """
    cands = _shared_data_candidates(sub)
    for cand in cands:
        if cand.is_dir() and all((cand / f).is_file() for f in files):
            return cand
    present = [c for c in cands if c.is_dir()]
    if present:
        missing = [f for f in files if not (present[0] / f).is_file()]
        raise FileNotFoundError(f"{present[0]}: missing {', '.join(missing)} (the shared data set '{sub}' is "
                                "incomplete)")
    raise FileNotFoundError(f"shared data '{sub}' not found: no shared/data/{sub} beside the checkout or the current "
                            f"directory (looked in {', '.join(str(c) for c in cands[:4])}, ... up to /)")
