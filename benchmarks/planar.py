"""Wall time of each built-in planar scenario, and per simulated second.

Usage: ``python benchmarks/planar.py [--repeat N] [--json PATH]``. Prints a table of
medians over N runs (default 3). The target is < 10 s of wall time per scenario on the
project's 2-core machine; the comparison column is that budget.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import statistics
import time

from dualnav.control.builtin import builtin_names, builtin_text
from dualnav.control.planar_scenario import load_planar_scenario
from dualnav.control.planar_simulator import simulate_planar

BUDGET_S = 10.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--json", help="write the figures to this file")
    parser.add_argument("names", nargs="*", help="scenarios (default: all built-in)")
    args = parser.parse_args()
    names = args.names or builtin_names("planar")
    print(
        f"# {os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}, GC enabled, "
        f"median of {args.repeat} runs"
    )
    print(
        f"{'scenario':<20}{'sim [s]':>9}{'wall [s]':>10}{'wall/sim s':>12}{'steps':>10}"
        f"{'vs 10 s budget':>16}"
    )
    results = {}
    for name in names:
        scenario = load_planar_scenario(name, builtin_text("planar", name))
        walls, steps = [], 0
        for _ in range(args.repeat):
            gc.collect()
            start = time.perf_counter()
            result = simulate_planar(scenario)
            walls.append(time.perf_counter() - start)
            steps = result.steps
        wall = statistics.median(walls)
        results[name] = {
            "wall_s": wall,
            "per_sim_second_s": wall / scenario.duration,
            "steps": steps,
            "duration_s": scenario.duration,
        }
        print(
            f"{name:<20}{scenario.duration:>9.1f}{wall:>10.2f}{wall / scenario.duration:>12.4f}"
            f"{steps:>10d}{wall / BUDGET_S:>15.2f}x"
        )
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(results, f, indent=2)


if __name__ == "__main__":
    main()
