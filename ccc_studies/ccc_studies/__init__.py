"""ccc_studies: the studies, reports and the in-process harness (world + truck software), apart from the
algorithms of ccc_ros and the world of sim_node."""


def study_subparsers(sub):
    """The sub-commands of ``ccc study`` (the ``study`` parser is added on first use)."""
    import argparse
    study = sub.choices.get("study") if hasattr(sub, "choices") else None
    if study is None:
        study = sub.add_parser("study", help="parameter studies of the truck loop")
        return study.add_subparsers(dest="study", required=True)
    return next(a for a in study._actions if isinstance(a, argparse._SubParsersAction))
