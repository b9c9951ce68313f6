"""Control steps per second of each simulated robot, in one run (uniform random controls).

    .venv/bin/python benchmarks/sim.py [--steps 300] [--repeats 3]

Prints a table (median and best of the repeats); the numbers depend on the machine and on what
else runs on it, so run it on a quiet machine.
"""

from __future__ import annotations

import argparse
import platform
import statistics

from rich.console import Console
from rich.table import Table

from stlctl.robots.descriptor import list_descriptors, load_robot
from stlctl.robots.system import steps_per_second


def rate(robot_name: str, steps: int, seed: int) -> float:
    return steps_per_second(load_robot(robot_name), steps, seed)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    table = Table(title=f"simulation speed ({platform.processor() or platform.machine()}, 1 process)")
    for col in ("robot", "dt [s]", "substeps", "steps/s median", "steps/s best", "real-time factor"):
        table.add_column(col, justify="right")
    for path in list_descriptors():
        robot = load_robot(path)
        rates = [rate(path.stem, args.steps, seed) for seed in range(args.repeats)]
        med = statistics.median(rates)
        table.add_row(robot.name, f"{robot.dt:.4g}", str(robot.substeps), f"{med:,.0f}", f"{max(rates):,.0f}",
                      f"{med * robot.dt:,.1f}x")
    Console().print(table)


if __name__ == "__main__":
    main()
