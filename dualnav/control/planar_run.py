"""One planar run from a scenario to its output files (``dualnav simulate``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from dualnav.control.planar_outputs import (
    output_dir,
    planar_metrics,
    run_label,
    write_metrics,
    write_trajectory,
)
from dualnav.control.planar_scenario import load_planar_scenario
from dualnav.control.planar_simulator import ProgressCallback, simulate_planar


def run_planar(
    source: str,
    text: str,
    out_dir: Path | None = None,
    progress: ProgressCallback | None = None,
    plot: bool = True,
    timing: bool = True,
) -> tuple[dict[str, Any], Path]:
    """Load, simulate and write ``trajectory.csv``, ``metrics.json`` and ``plot.png``.

    The outputs are written also when the run stopped early (collision, Ctrl-C); then
    ``metrics["status"]`` says why and ``metrics["complete"]`` is false.

    ``timing=False`` writes ``wall_time_s`` as null, so that two runs of the same file
    give byte-identical outputs.

    Returns:
        The metrics and the output directory.
    """
    scenario = load_planar_scenario(source, text)
    with output_dir(out_dir, run_label(str(source), scenario.name)) as out:
        result = simulate_planar(scenario, progress=progress)
    metrics = planar_metrics(scenario, result)
    if not timing:  # the only field that differs between two runs of the same file
        metrics["wall_time_s"] = None
    write_trajectory(out / "trajectory.csv", scenario, result)
    write_metrics(out / "metrics.json", metrics)
    if plot:
        from dualnav.viz.planar_plot import plot_planar

        plot_planar(scenario, result, out / "plot.png")
    return metrics, out
