"""Regenerate the figures and numbers of docs/analysis.md (chapter 2 reproduction). From the repo root:

    PYTHONPATH=ccc_ros python docs/figures/analysis/generate.py [--quick] [--only fig26 ... sigma_cr]

Writes PNGs and numbers.json next to this file (the figures are made by ccc_studies.figures.analysis, which
``ccc reproduce --chapters 2`` runs as well, into its --out). Takes a few minutes on two cores (--quick: coarser
grids, no sigma bisections).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ccc_studies.figures.analysis import generate

OUT = Path(__file__).resolve().parent


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--quick", action="store_true")
    p.add_argument("--only", nargs="+", help="only these steps (fig26 ... fig213, sigma_cr); merges numbers.json")
    args = p.parse_args(argv)
    path = OUT / "numbers.json"
    numbers: dict = json.loads(path.read_text()) if args.only and path.exists() else {}
    generate(OUT, 80 if args.quick else 200, numbers, args.only, sigma=not args.quick)
    path.write_text(json.dumps(numbers, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
