"""Write requirements.lock from the .venv: every distribution pip installed, pinned (run with .venv's python).

Distributions that the ROS wheels carry inside them (egg-info without an INSTALLER record, e.g. action_msgs)
are not on any index and are left out: pip installs them again from their ros-jazzy-* wheel.
"""
import importlib.metadata as md
from pathlib import Path

pins = sorted({(d.metadata["Name"].lower(), d.version) for d in md.distributions() if d.read_text("INSTALLER")})
lock = Path(__file__).resolve().parents[1] / "requirements.lock"
lock.write_text("# Pinned versions of everything pip installed in .venv. Regenerate: .venv/bin/python tools/freeze.py\n"
                + "".join(f"{name}=={version}\n" for name, version in pins))
print(f"{lock}: {len(pins)} pins")
