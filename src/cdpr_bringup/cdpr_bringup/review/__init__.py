"""cdpr-review: summary, ``summary.json`` and plots of one recorded run.

Reads a bag directory written by the recorder (or any rosbag2/MCAP bag with the same topics)
without ROS: messages are decoded from the schemas stored in the MCAP file (``mcap_ros2``).
A bag whose recorder was killed is read up to its last complete chunk. A damaged or short bag
(fewer messages than its own summary says; :mod:`cdpr_bringup.bagread`) is reviewed as far as it
can be read, the loss is counted, and the exit code is 2. Missing topics are reported, never
fatal. Keys of ``summary.json`` are documented in ``docs/recording.md``.
Plots use simulated time (header stamps) or path progress (arc length [m]), never the
recording's wall-clock time: the controller runs faster than real time.

Modules: :mod:`.load` (bag -> decoded messages), :mod:`.common` (the records and helpers all
share), :mod:`.series` (margin and length series),
:mod:`.summary` (the summary dict), :mod:`.text` (printed summary), :mod:`.plots` (PNGs).

Usage: ``cdpr-review <bag> [--no-plots] [--json-only] [--quiet]``
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from ..bagdir import BagError
from ..bagread import CORRUPT_BAG
from .load import (CONTROLLER_STATES, EXPECTED_TOPICS, PLAN_ERROR_NAMES, BagContents, Recorded, load_bag,
                   trajectory_arrays)
from .plots import write_plots
from .common import trajectory_start_offset
from .series import LengthSeries, MarginSeries, executed_margin_series, length_series, planned_margin_series
from .summary import summarize
from .text import format_summary

__all__ = ["BagContents", "BagError", "CONTROLLER_STATES", "EXPECTED_TOPICS", "LengthSeries", "MarginSeries",
           "PLAN_ERROR_NAMES", "Recorded", "executed_margin_series", "format_summary", "length_series",
           "load_bag", "main", "planned_margin_series", "review", "summarize", "trajectory_arrays",
           "trajectory_start_offset", "write_plots"]


def review(bag: str | Path, plots: bool = True, write_json: bool = True) -> dict[str, Any]:
    """Load, summarize, and (optionally) write ``summary.json`` and plots into the bag directory."""
    contents = load_bag(bag)
    summary = summarize(contents)
    if plots:
        try:
            summary["plots"] = write_plots(contents, summary, contents.path)
        except Exception as exc:  # noqa: BLE001 - the summary is more important than the pictures
            summary["notes"].append(f"plots failed: {exc!r}")
    if write_json:
        (contents.path / "summary.json").write_text(json.dumps(summary, indent=2, default=_json_default) + "\n")
    return summary


def _json_default(o: Any) -> Any:
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def main(argv: list[str] | None = None) -> int:
    """``cdpr-review <bag> [--no-plots] [--quiet] [--reindex]``; exit 0 if the run succeeded, 1 if it
    did not, 2 if the bag cannot be read whole (not a bag, not MCAP, damaged or short: the summary
    of what could be read is still printed and written)."""
    ap = argparse.ArgumentParser(prog="cdpr-review", description=__doc__.split("\n")[0])
    ap.add_argument("bag", help="bag directory (runs/<name>/) or .mcap file")
    ap.add_argument("--no-plots", action="store_true", help="do not write PNG plots")
    ap.add_argument("--quiet", action="store_true", help="do not print the summary")
    ap.add_argument("--reindex", action="store_true",
                    help="first repair a bag whose recorder was killed (rewrites its index and metadata)")
    args = ap.parse_args(argv)
    try:
        if args.reindex:
            from ..bagdir import reindex
            reindex(args.bag)
        summary = review(args.bag, plots=not args.no_plots)
    except BagError as exc:
        print(f"cdpr-review: error [{exc.code}]: {exc}", file=sys.stderr)
        return 2
    if not args.quiet:
        print(format_summary(summary))
        print(f"  summary.json     : {Path(summary['bag']['path']) / 'summary.json'}")
    integrity = summary["bag"]["integrity"]
    if not integrity["intact"]:
        for f in integrity["files"]:
            if not f["intact"]:
                print(f"cdpr-review: error [{CORRUPT_BAG}]: {f['problem']}", file=sys.stderr)
        return 2
    return 0 if summary["success"] else 1



if __name__ == "__main__":
    sys.exit(main())
