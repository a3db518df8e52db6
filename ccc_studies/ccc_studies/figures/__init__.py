"""Figure and number generators of the docs/ studies, writing into a given folder (docs/figures scripts and
``ccc reproduce`` call them)."""
