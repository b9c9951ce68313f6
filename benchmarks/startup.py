"""Start-up time of the command line: wall time of whole ``stlctl`` processes, as a user sees it.

    .venv/bin/python benchmarks/startup.py [--repeat 5]

Each command runs ``--repeat`` times in a fresh process (the first run is a warm-up for the disk
cache and is not counted); the table gives the median and the fastest wall time, and whether the
process imported torch (``-X importtime`` of one extra run). Goal (issue 11): ``check`` and
``monitor`` on the example specs in <= 1 s.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
EX = REPO / "stlctl" / "resources" / "specs" / "examples"
COMMANDS = {
    "python -c pass (the interpreter alone)": [sys.executable, "-c", "pass"],
    "python -c 'import torch' (for scale)": [sys.executable, "-c", "import torch"],
    "import stlctl": [sys.executable, "-c", "import stlctl"],
    "stlctl --help": [sys.executable, "-m", "stlctl", "--help"],
    "check temperature.stl": [sys.executable, "-m", "stlctl", "check", str(EX / "temperature.stl")],
    "check examples/temperature (by name)": [sys.executable, "-m", "stlctl", "check", "examples/temperature"],
    "monitor temperature (2 CSV)": [sys.executable, "-m", "stlctl", "monitor", str(EX / "temperature.stl"),
                                    str(EX / "heater_ok.csv"), str(EX / "heater_overshoot.csv")],
    "monitor planar_reach --json": [sys.executable, "-m", "stlctl", "monitor", str(EX / "planar_reach.stl"),
                                    str(EX / "planar_arc.csv"), str(EX / "planar_straight.csv"), "--json"],
    "check point_mass_reach --robot": [sys.executable, "-m", "stlctl", "check", "point_mass_reach", "--robot",
                                       "point_mass"],
    "check baxter_pick_place --robot": [sys.executable, "-m", "stlctl", "check", "baxter_pick_place", "--robot",
                                        "baxter"],
}


def wall(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    res = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, env={**os.environ, "OMP_NUM_THREADS": "1"})
    dt = time.perf_counter() - t0
    if res.returncode not in (0, 3):
        raise SystemExit(f"{' '.join(cmd)} failed ({res.returncode}):\n{res.stderr[-2000:]}")
    return dt


def imports_torch(cmd: list[str]) -> bool:
    if "import torch" in cmd[-1]:
        return True
    res = subprocess.run([cmd[0], "-X", "importtime", *cmd[1:]], capture_output=True, text=True, cwd=REPO)
    return any(line.rsplit("|", 1)[-1].strip() == "torch" for line in res.stderr.splitlines()
               if line.startswith("import time:"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    print("| command | median | fastest | imports torch |")
    print("|---|---|---|---|")
    for label, cmd in COMMANDS.items():
        wall(cmd)  # warm-up
        times = [wall(cmd) for _ in range(args.repeat)]
        print(f"| `{label}` | {statistics.median(times):.2f} s | {min(times):.2f} s | "
              f"{'yes' if imports_torch(cmd) else 'no'} |", flush=True)


if __name__ == "__main__":
    main()
