"""Make the README's walk pictures: docs/walk-plot.png and docs/walk.gif.

Runs the CLI as a user would, on the bundled profile and the dry-run backend, for one
representative walk (20 cm right, 10 cm forward, a 30° right turn)::

    python docs/make_pictures.py

Needs matplotlib (``pip install '.[plot]'``).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
COMMAND = ["--dx", "20", "--dz", "10", "--phi", "30"]


def main() -> int:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    with tempfile.TemporaryDirectory() as folder:  # the dry-run servos' state stays out of the way
        args = [sys.executable, "-m", "spidercal", "walk", *COMMAND, "--fast",
                "--plot", "docs/walk-plot.png", "--animate", "docs/walk.gif",
                "--state", str(Path(folder) / "state.json")]
        print("$", " ".join(["spidercal"] + args[3:]))
        return subprocess.run(args, env=env, cwd=ROOT).returncode


if __name__ == "__main__":
    sys.exit(main())
