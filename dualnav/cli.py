"""The ``dualnav`` command line: ``simulate`` (planar laws), ``run`` (robot), ``demo``.

Exit status: 0 on a completed run (converged or not: that is in the metrics), 2 on a bad
input with one line on standard error naming the key, the value and what was expected,
130 when interrupted (the outputs gathered so far are still written, marked incomplete).
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from dualnav.errors import DualnavError, DualnavWarning

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130


class _Progress:
    """Progress on standard error for runs longer than a couple of seconds."""

    def __init__(self, label: str, quiet: bool) -> None:
        self.label = label
        self.quiet = quiet
        self.start = time.perf_counter()
        self.shown = False
        self.last = 0.0

    def __call__(self, t: float, duration: float) -> None:
        if self.quiet:
            return
        elapsed = time.perf_counter() - self.start
        if elapsed < 2.0 or elapsed - self.last < 2.0:
            return
        self.last = elapsed
        self.shown = True
        fraction = t / duration if duration > 0 else 1.0
        print(
            f"{self.label}: t = {t:.2f} / {duration:g} s ({100 * fraction:.0f} %), "
            f"{elapsed:.1f} s elapsed",
            file=sys.stderr,
            flush=True,
        )


def _format_value(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, dict):
        return "/".join(_format_value(v) for v in value.values())
    return str(value)


def format_metrics_table(metrics: dict[str, Any]) -> str:
    """A plain-text table of the per-agent metrics, with the run summary above it."""
    head = [f"{metrics['scenario']} ({metrics.get('law', '')}): status {metrics.get('status')}"]
    summary: dict[str, Any] = {
        k: metrics[k]
        for k in ("duration", "wall_time_s", "collision", "constraint_violation")
        if k in metrics
    }
    for key in ("ticks", "qp_failures", "min_joint_limit_margin", "min_hand_separation"):
        if key in metrics:
            summary[key] = metrics[key]
    head.append("  " + ", ".join(f"{k} = {_format_value(v)}" for k, v in summary.items()))
    agents = metrics.get("agents", {})
    if not agents:
        return "\n".join(head)
    columns = ["agent"] + list(next(iter(agents.values())).keys())
    labels = {
        "final_position_error": "pos err [m]",
        "final_heading_error": "head err [rad]",
        "min_distance_to_agents": "min dist [m]",
        "min_obstacle_clearance": "min clear [m]",
        "min_margin": "margin dmax/dmin/ang",
        "path_length": "path [m]",
    }
    rows: list[list[str]] = [[str(labels.get(c, c)) for c in columns]]
    for name, values in agents.items():
        rows.append([name] + [_format_value(values[c]) for c in columns[1:]])
    widths = [max(len(r[i]) for r in rows) for i in range(len(columns))]
    lines = ["  ".join(cell.rjust(w) for cell, w in zip(r, widths, strict=False)) for r in rows]
    return "\n".join(head + [lines[0], "-" * len(lines[0])] + lines[1:])


def _scenario_text(kind: str, command: str, args: argparse.Namespace) -> tuple[str, str] | None:
    """The scenario's ``(source, text)``; ``None`` when ``--list`` or ``--print`` did the job."""
    from dualnav.control.builtin import builtin_names, resolve

    if args.list:
        print("\n".join(builtin_names(kind)))
        return None
    if args.scenario is None:
        raise DualnavError(f"{command}: give a scenario file or a built-in name (see --list)")
    source, text = resolve(kind, args.scenario)
    if args.print:
        sys.stdout.write(text)
        return None
    return source, text


def _check_command(kind: str, source: str, text: str) -> None:
    """A planar file given to ``run`` (or a robot file to ``simulate``) names the right one.

    Without this the loader only sees an unknown or a missing key. A file that is not
    valid TOML is left to the loader's own message.
    """
    import tomllib

    try:
        keys = set(tomllib.loads(text))
    except tomllib.TOMLDecodeError:
        return
    if kind == "robot" and {"law", "agents"} & keys and not {"robot", "arms", "fingers"} & keys:
        raise DualnavError(
            f"{source}: this is a planar scenario (top-level `law`, `[[agents]]`): run it with "
            "`dualnav simulate`; `dualnav run` takes robot scenarios (SCENARIOS.md §2)"
        )
    if kind == "planar" and {"robot", "arms", "fingers"} & keys and "law" not in keys:
        raise DualnavError(
            f"{source}: this is a robot scenario (`robot`, `[arms]`, `[fingers]`): run it with "
            "`dualnav run`; `dualnav simulate` takes planar scenarios (SCENARIOS.md §1)"
        )


def _cmd_simulate(args: argparse.Namespace) -> int:
    found = _scenario_text("planar", "simulate", args)
    if found is None:
        return 0
    source, text = found
    _check_command("planar", source, text)
    from dualnav.control.planar_run import run_planar

    scenario_out = Path(args.out) if args.out else None
    progress = _Progress(args.scenario, args.quiet)
    metrics, out_dir = run_planar(
        source,
        text,
        scenario_out,
        progress=progress,
        plot=not args.no_plot,
        timing=not args.no_timing,
    )
    if not args.quiet:
        print(format_metrics_table(metrics))
        print(f"outputs: {out_dir}")
    if metrics["status"] not in ("completed", "interrupted"):
        print(f"dualnav: warning: the run stopped early: {metrics['message']}", file=sys.stderr)
    return EXIT_INTERRUPTED if metrics["status"] == "interrupted" else 0


def _cmd_run(args: argparse.Namespace) -> int:
    found = _scenario_text("robot", "run", args)
    if found is None:
        return 0
    source, text = found
    _check_command("robot", source, text)
    from dualnav.control.robot_run import run_robot_scenario

    progress = _Progress(args.scenario, args.quiet)
    metrics, out_dir = run_robot_scenario(
        source,
        text,
        Path(args.out) if args.out else None,
        html=args.html,
        viewer=args.viewer,
        progress=progress,
        plot=not args.no_plot,
        timing=not args.no_timing,
    )
    if not args.quiet:
        print(format_metrics_table(metrics))
        print(f"outputs: {out_dir}")
        if args.html:
            print(f"animation: {Path(out_dir) / 'animation.html'}")
    if metrics.get("message") and metrics.get("status") != "interrupted":
        # held agents, ticks without a QP solution, a hand that did not move as a unicycle
        print(f"dualnav: warning: {metrics['message']}", file=sys.stderr)
    return EXIT_INTERRUPTED if metrics.get("status") == "interrupted" else 0


def _cmd_demo(args: argparse.Namespace) -> int:
    """``make demo``: the built-in robot scenario ``grasp`` with its animation page."""
    out = Path(args.out) / "grasp"
    return _cmd_run(build_parser().parse_args(["run", "grasp", "--out", str(out), "--html"]))


def _add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    """The arguments ``simulate`` and ``run`` share."""
    parser.add_argument("scenario", nargs="?", help="scenario TOML file or built-in name")
    parser.add_argument(
        "--out", help="output directory (default: out/STEM for FILE.toml, out/NAME for a built-in)"
    )
    parser.add_argument("--list", action="store_true", help="list the built-in scenarios")
    parser.add_argument("--print", action="store_true", help="print the scenario's TOML")
    parser.add_argument("--quiet", action="store_true", help="print nothing but errors")
    parser.add_argument("--no-plot", action="store_true", help="do not draw plot.png")
    parser.add_argument(
        "--no-timing",
        action="store_true",
        help="write wall-clock fields as null: byte-identical reruns",
    )


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``dualnav``."""
    parser = argparse.ArgumentParser(
        prog="dualnav",
        description="Decentralized navigation functions for dual-arm robots with fingers.",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    sim = sub.add_parser("simulate", help="run a planar scenario (agents only, no robot)")
    _add_scenario_arguments(sim)
    sim.set_defaults(func=_cmd_simulate)

    run = sub.add_parser("run", help="run a robot scenario through the QP")
    _add_scenario_arguments(run)
    run.add_argument("--html", action="store_true", help="write animation.html (meshcat)")
    run.add_argument("--viewer", action="store_true", help="show the run in a live meshcat window")
    run.set_defaults(func=_cmd_run)

    demo = sub.add_parser("demo", help="run the main demonstration and print its metrics")
    demo.add_argument("--out", default="out", help="output directory (default: out)")
    demo.set_defaults(func=_cmd_demo)
    return parser


def _show_warning(
    message: Warning | str, category: type[Warning], *_: object, **__: object
) -> None:
    """Warnings as one line on stderr, like the errors (no file and line of our source)."""
    print(f"dualnav: warning: {message}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``dualnav`` command; returns the exit status."""
    args = build_parser().parse_args(argv)
    previous = _stop_on_sigterm()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("once", DualnavWarning)  # each message once per run
            warnings.showwarning = _show_warning
            return int(args.func(args))
    except DualnavError as exc:
        print(f"dualnav: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as exc:  # mostly an output that cannot be written (permissions, disk full)
        where = f"{exc.filename!s}: " if exc.filename else ""
        print(f"dualnav: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("dualnav: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _raise_interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def _stop_on_sigterm() -> Any:
    """Make SIGTERM stop a run as Ctrl-C does; return the previous handler.

    ``timeout``, a batch scheduler or ``kill`` then get the outputs gathered so far,
    marked ``interrupted``. ``None`` outside the main thread, where handlers cannot be set.
    """
    if threading.current_thread() is not threading.main_thread():
        return None
    return signal.signal(signal.SIGTERM, _raise_interrupt)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
