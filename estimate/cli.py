"""``jcor estimate TRIAL... [--hand ...] [--model ...] [--json OUT] [--plot DIR]``.

Reads each trial (C3D, TRC or Vicon CSV), fills short gaps with a cubic spline, estimates the
joint centres, prints the paper's Table 1 and writes the JSON and the figures. A trial that
cannot be used is reported and skipped; the others still run, and the exit code is 1.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

log = logging.getLogger(__name__)


def configure(parser: argparse.ArgumentParser) -> None:
    from estimate.optimize import Bounds, SolverOptions
    from estimate.trial import EstimateOptions
    from jcor.options import add_option
    from recon.options import ReconOptions

    parser.add_argument(
        "trials",
        nargs="+",
        type=Path,
        metavar="TRIAL",
        help="marker trajectories (.c3d, .trc, .csv), one flexion-extension trial each, in mm",
    )
    add_option(
        parser, "--hand", EstimateOptions, "hand", help="which hand; checked against the data"
    )
    add_option(
        parser,
        "--hand-check",
        EstimateOptions,
        "hand_check",
        help="when the data look like the other hand (or RWRA and RWRB swapped): error stops, "
        "warn fits anyway",
    )
    add_option(
        parser,
        "--model",
        SolverOptions,
        "model",
        help="joint-centre model: consistent, or paper, the paper's own, biased by up to ~1 mm",
    )
    add_option(
        parser,
        "--mcp-reference",
        SolverOptions,
        "mcp_reference",
        help="direction proximal of MCP: the wrist frame's -y axis, or the line to the wrist "
        "midpoint",
    )
    parser.add_argument("--json", type=Path, metavar="OUT", help="write results as JSON")
    parser.add_argument(
        "--plot", type=Path, metavar="DIR", help="write Fig. 3 and the link-length figure per trial"
    )
    add_option(
        parser,
        "--max-gap",
        ReconOptions,
        "max_gap_frames",
        metavar="FRAMES",
        help="fill gaps up to this many frames with a cubic spline; 0: no filling",
    )
    add_option(
        parser,
        "--thickness",
        Bounds,
        "thickness_mm",
        nargs=3,
        metavar=("DIP", "PIP", "MCP"),
        help="upper bounds of |d_1..3| in mm",
    )
    add_option(
        parser,
        "--finger-length",
        Bounds,
        "finger_length_mm",
        metavar="MM",
        help="upper bound of every |L_i| in mm",
    )
    add_option(
        parser,
        "--min-flexion-range",
        EstimateOptions,
        "min_flexion_range_deg",
        metavar="DEG",
        help="a joint flexing less than this is reported as not identifiable",
    )
    parser.add_argument(
        "--convert-units",
        action="store_true",
        help="accept files declared in m or cm and convert them to mm",
    )


def run(args: argparse.Namespace) -> int:
    from estimate.optimize import Bounds, SolverOptions
    from estimate.table import trial_table
    from estimate.trial import EstimateOptions, estimate_trial
    from jcor.errors import JcorError
    from jcor.outputs import OutputSet
    from recon.formats import read_trajectory
    from recon.gapfill import fill_gaps_spline

    options = EstimateOptions(
        hand=args.hand,
        hand_check=args.hand_check,
        solver=SolverOptions(
            model=args.model,
            mcp_reference=args.mcp_reference,
            bounds=Bounds(
                thickness_mm=tuple(args.thickness_mm), finger_length_mm=args.finger_length_mm
            ),
        ),
        min_flexion_range_deg=args.min_flexion_range_deg,
    )
    # every output is checked before the first trial is read and written together at the end
    outputs = OutputSet("jcor estimate", inputs=args.trials)
    if args.json:
        outputs.file("--json", args.json)
    if args.plot:
        from estimate.plots import plot_paths

        outputs.files_in("--plot", args.plot)
        for path in args.trials:
            for figure in plot_paths(args.plot, path.stem):
                outputs.file("--plot", figure)
    with outputs:
        names = options.finger_markers + options.hand_markers
        results, failed = [], []
        for path in args.trials:
            try:
                traj = read_trajectory(path, markers=names, convert_units=args.convert_units)
                if args.max_gap_frames > 0:
                    gaps = fill_gaps_spline(traj, max_gap_frames=args.max_gap_frames)
                    traj = gaps.trajectory
                    if gaps.filled:
                        log.info(
                            "%s: filled %d gaps (%d samples) with a cubic spline",
                            path,
                            len(gaps.filled),
                            sum(g.length for g in gaps.filled),
                        )
                    for gap in gaps.unfilled:
                        log.warning(
                            "%s: %s frames %d-%d left empty (gap of %d > --max-gap %d)",
                            path,
                            gap.marker,
                            gap.start + traj.first_frame,
                            gap.stop - 1 + traj.first_frame,
                            gap.length,
                            args.max_gap_frames,
                        )
                result = estimate_trial(traj, options, name=path.stem)
            except (JcorError, ValueError, OSError) as exc:
                message = str(exc) if str(path) in str(exc) else f"{path}: {exc}"
                print(f"jcor estimate: error: {message}", file=sys.stderr)
                failed.append((path, str(exc)))
                continue
            results.append(result)

        if results:
            print(
                f"model: {options.solver.model}, hand: {options.hand}, "
                f"MCP reference: {options.solver.mcp_reference}"
            )
            print(trial_table(results).format())
            for r in results:
                flex = ", ".join(f"{v:.0f}°" for v in r.flexion_range_deg)
                conv = "converged" if r.converged else f"NOT converged ({r.message})"
                print(
                    f"{r.name}: flexion range DIP/PIP/MCP {flex}; {conv} in {r.iterations} "
                    f"evaluations; frames used {int(r.used.sum())}/{r.used.size}"
                )
        if args.json and results:
            from estimate.report import write_results_json

            write_results_json(args.json, results)
        if args.plot and results:
            from estimate.plots import plot_link_lengths, plot_paths, plot_wrist_frame_trial

            for r in results:
                wrist_frame, link_lengths = plot_paths(args.plot, r.name)
                plot_wrist_frame_trial(r, wrist_frame)
                plot_link_lengths(r, link_lengths)
    for path in outputs.written:
        print(f"wrote {path}")
    if failed:
        nothing = "; no file was written" if (args.json or args.plot) and not results else ""
        print(
            f"{len(failed)} of {len(args.trials)} trials failed and are not in the "
            f"output: {', '.join(str(p) for p, _ in failed)}{nothing}"
        )
        return 1
    return 0
