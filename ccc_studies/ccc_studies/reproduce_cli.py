"""``ccc reproduce [--chapters 2,3,4,5] [--quick] [--only ID ...] [--out DIR]``: re-run the dissertation's
quantitative claims (:mod:`ccc_studies.fidelity`) and write DIR/report.md, DIR/report.json and the figures.

Exit 1 when a claim that the committed report (docs/reproduce/report.json) calls reproduced no longer is (the
regression gate), naming it; 2 on bad arguments.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from ccc_ros.cli.progress import Progress

COMMITTED = Path("docs") / "reproduce" / "report.json"


def add_parser(sub) -> None:
    """Add ``reproduce``."""
    p = sub.add_parser("reproduce", help="re-run the dissertation's claims and write a fidelity report",
                       description=__doc__)
    p.add_argument("--chapters", default="2,3,4,5", help="comma-separated chapters (default 2,3,4,5)")
    p.add_argument("--quick", action="store_true", help="coarser grids, no graph runs (chapter 5 offline only)")
    p.add_argument("--only", nargs="+", default=None, metavar="ID",
                   help="only the claim groups whose id starts with one of these (e.g. ch2.xi_cr ch2.cases)")
    p.add_argument("--out", type=Path, default=Path("reproduce"), help="output folder (default ./reproduce)")
    p.add_argument("--against", type=Path, default=None,
                   help="the committed report to gate against (default docs/reproduce/report.json of the checkout)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=cmd_reproduce)


def select(claims, chapters: set[int], quick: bool, only: list[str] | None):
    """The claim groups to run."""
    return [c for c in claims if c.chapter in chapters and not (quick and c.full_only)
            and (not only or any(c.id.startswith(o) or o.startswith(c.id) for o in only))]


def regressions(results: list[dict], committed: dict) -> list[str]:
    """Ids that the committed report calls reproduced and this run does not (claims not run are not judged)."""
    was = {r["id"]: r["verdict"] for r in committed.get("claims", [])}
    return [r["id"] for r in results if was.get(r["id"]) == "reproduced" and r["verdict"] != "reproduced"]


def markdown(report: dict) -> str:
    """report.md: the verdict table, then per claim the reason and figures."""
    L = [f"# Fidelity report (`{report['command']}`)", "",
         f"{report['counts']}; run {report['finished']}, {report['wall_s']:.0f} s wall"
         + (" (--quick: coarser grids, chapter 5 offline only)" if report["quick"] else ""), "",
         "| claim | where | paper | ccc | verdict |", "|---|---|---|---|---|"]
    cell = lambda x: str(x).replace("|", "\\|")  # noqa: E731  (|G| inside a table cell)
    for r in report["claims"]:
        L.append(f"| `{r['id']}` | {cell(r['where'])} | {cell(r['paper'])} | {cell(r['ccc'])} | **{r['verdict']}** |")
    L += ["", "## Claims", ""]
    for r in report["claims"]:
        L.append(f"- **`{r['id']}`** ({r['where']}): {r['claim']}. Verdict: {r['verdict']}"
                 + (f" — {r['reason']}" if r["reason"] else "") + ".")
        for f in r["figures"]:
            L.append(f"  ![{f}]({f})")
    if report.get("wall_s_per_group"):
        L += ["", "## Wall time per claim group", "", "| group | s |", "|---|---|"]
        L += [f"| `{k}` | {v:.0f} |" for k, v in report["wall_s_per_group"].items()]
    if report.get("errors"):
        L += ["", "## Claims that failed to run", ""] + [f"- `{k}`: {v}" for k, v in report["errors"].items()]
    return "\n".join(L) + "\n"


def cmd_reproduce(args) -> int:
    """Run the selected claims, write the report, gate against the committed one."""
    from . import fidelity
    try:
        chapters = {int(x) for x in args.chapters.split(",") if x.strip()}
    except ValueError:
        print(f"ccc reproduce: --chapters {args.chapters!r} must be comma-separated numbers 2..5", file=sys.stderr)
        return 2
    if not chapters or not chapters <= {2, 3, 4, 5}:
        print(f"ccc reproduce: --chapters {args.chapters!r}: chapters are 2, 3, 4 and 5", file=sys.stderr)
        return 2
    todo = select(fidelity.CLAIMS, chapters, args.quick, args.only)
    if not todo:
        print(f"ccc reproduce: no claim matches --chapters {args.chapters} --only {args.only}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    bar = Progress("ccc reproduce", sum(c.cost for c in todo), "units", quiet=args.quiet, decimals=0)
    t0 = time.time()
    done, results, errors, timings = 0.0, [], {}, {}
    for c in todo:
        started = time.time()
        ctx = fidelity.Context(out=args.out, quick=args.quick, progress=lambda note, c=c: bar.update(done, f"{c.id}: {note}"))
        try:
            results += [r.as_dict() for r in c.fn(ctx)]
        except Exception as exc:   # a claim that cannot run is reported, the others still run
            errors[c.id] = f"{type(exc).__name__}: {exc}"
        timings[c.id] = round(time.time() - started, 1)
        done += c.cost
        bar.update(done, c.id)
    bar.close()
    counts = {v: sum(r["verdict"] == v for r in results) for v in fidelity.VERDICTS}
    cmd = "ccc reproduce" + (f" --chapters {args.chapters}" if chapters != {2, 3, 4, 5} else "") \
        + (" --quick" if args.quick else "") + (f" --only {' '.join(args.only)}" if args.only else "")
    report = {"command": cmd, "quick": args.quick, "chapters": sorted(chapters),
              "finished": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "wall_s": time.time() - t0,
              "counts": ", ".join(f"{n} {v}" for v, n in counts.items()), "claims": results, "errors": errors,
              "wall_s_per_group": timings,
              "study_modules": fidelity.STUDY_MODULES}
    (args.out / "report.json").write_text(json.dumps(report, indent=1, default=float) + "\n")
    (args.out / "report.md").write_text(markdown(report))
    print(markdown(report))
    against = args.against
    if against is None:
        root = fidelity.repo_root()
        against = root / COMMITTED
    if against.is_file() and against.resolve() != (args.out / "report.json").resolve():
        lost = regressions(results, json.loads(against.read_text()))
        lost += [k for k in errors]
        if lost:
            print(f"ccc reproduce: no longer reproduced (the committed {against} says reproduced, or the claim "
                  f"failed to run): {', '.join(lost)}", file=sys.stderr)
            return 1
    elif errors:
        print(f"ccc reproduce: failed to run: {', '.join(errors)}", file=sys.stderr)
        return 1
    return 0
