"""Racing saves: pairs of `spidercal record` started at the same moment on one profile.

    python -m benchmarks.race [PAIRS]

Each pair flips two different servos' directions in a fresh copy of the bundled profile;
both changes and both history entries must remain (a lost update is one missing). Prints
the count of pairs, of lost updates, and the median time of a pair.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    from spidercal.profile import read_profile, resolve_profile

    pairs = int((argv or sys.argv[1:] or ["100"])[0])
    base = resolve_profile(None).read_text(encoding="utf-8")
    lost, failed, times = 0, 0, []
    with tempfile.TemporaryDirectory() as folder:
        for k in range(pairs):
            robot = Path(folder) / f"robot{k}.yaml"
            robot.write_text(base, encoding="utf-8")
            started = time.perf_counter()
            procs = [subprocess.Popen([sys.executable, "-m", "spidercal", "record", servo, "direction", "--profile", str(robot)],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.PIPE) for servo in ("RF.2", "LB.3")]
            codes = [p.wait(120) for p in procs]
            times.append(time.perf_counter() - started)
            failed += sum(code != 0 for code in codes)
            after = read_profile(robot)
            flipped = {e.what for e in after.history if e.what.endswith(".direction")}
            lost += 2 - len(flipped & {"legs.RF.joints[1].direction", "legs.LB.joints[2].direction"})
    print(f"{pairs} racing pairs of `record`: {lost} lost updates, {failed} commands failed; "
          f"a pair takes {statistics.median(times):.2f} s (median)")
    return 1 if lost or failed else 0


if __name__ == "__main__":
    sys.exit(main())
