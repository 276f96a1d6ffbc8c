"""``jcor estimate TRIAL... [--hand ...] [--model ...] [--fingers 2,4] [--plane finger|wrist]
[--rename MAP] [--json OUT] [--plot DIR] [--centres OUT]``.

Every finger whose markers a trial holds (TIPn, DIPn, PIPn, MCPn for n = 2..5; ``--fingers``
picks some) is estimated on its own, in its own flexion plane (``--plane``), and printed as
its own Table 1 block.

Reads each trial (C3D, TRC or Vicon CSV), maps the lab's marker names onto the roles
(``--rename``), fills short gaps with a cubic spline where its estimated error is within
``--fill-tolerance`` (``--no-filled``: uses no gap-filled sample at all), estimates the joint
centres, prints the paper's Table 1 (and per trial how many of the frames used hold
gap-filled markers) and writes the JSON, the figures and the centres as virtual markers. A
trial that cannot be used is reported and skipped; the others still run, and the exit code
is 1.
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
    from recon.cli import add_fill_tolerance_argument
    from recon.options import ReconOptions

    parser.add_argument(
        "trials",
        nargs="+",
        type=Path,
        metavar="TRIAL",
        help="marker trajectories (.c3d, .trc, .csv, .tsv), one flexion-extension trial each, "
        "in mm",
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
    parser.add_argument(
        "--fingers",
        metavar="DIGITS",
        help="estimate only these digits, e.g. 2,4 (2 index, 3 middle, 4 ring, 5 little); "
        "default: every finger whose TIPn, DIPn, PIPn and MCPn the trial holds",
    )
    add_option(
        parser,
        "--plane",
        EstimateOptions,
        "plane",
        help="where each finger is measured: finger, its own flexion plane fitted to its "
        "markers; wrist, the x-y plane of the wrist frame (the paper's projection)",
    )
    parser.add_argument(
        "--rename",
        metavar="MAP",
        help="map the file's marker names onto jcor's (TIP2, DIP2, PIP2, MCP2, MCP3, RWRA, "
        "RWRB): LAB=ROLE pairs such as R_TIP2=TIP2,R_DIP2=DIP2, or a .toml file with a "
        "[rename] table",
    )
    parser.add_argument("--json", type=Path, metavar="OUT", help="write results as JSON")
    parser.add_argument(
        "--centres",
        metavar="OUT",
        help="write each trial's markers with its joint centres DIP2_JC, PIP2_JC, MCP2_JC "
        "(and DIP3_JC ... for the other fingers; of --model) as virtual markers in the lab frame "
        "(.c3d, .trc, .csv, .tsv); with several "
        "trials put {trial} in the name, e.g. jc/{trial}.c3d",
    )
    parser.add_argument(
        "--plot",
        type=Path,
        metavar="DIR",
        help="write Fig. 3 and the link-length figure per trial and finger (the index "
        "finger's as <trial>_wrist_frame.png, another's as <trial>_digit3_wrist_frame.png)",
    )
    parser.add_argument(
        "--report",
        type=Path,
        metavar="DIR",
        help="write DIR/report.html: Table 1, each trial's fit, its figures and a 3D view of its "
        "markers and joint centres through the trial, in one page that opens offline",
    )
    add_option(
        parser,
        "--max-gap",
        ReconOptions,
        "max_gap_frames",
        metavar="FRAMES",
        help="fill gaps up to this many frames with a cubic spline; 0: no filling",
    )
    add_fill_tolerance_argument(parser, "a spline fill")
    add_option(
        parser,
        "--no-filled",
        EstimateOptions,
        "use_filled",
        help="leave out the gap-filled samples (those the file flags, and no spline fill): "
        "a frame with one among the seven markers is not used",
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


def centres_paths(template: str, trials) -> list[Path]:
    """The ``--centres`` file of each trial: ``template`` with ``{trial}`` replaced by the
    trial's name (:func:`jcor.names.unique_names`, as one file-name part).

    Raises
    ------
    JcorError
        Several trials and no ``{trial}`` in ``template`` (they would share one file).
    """
    from jcor.errors import JcorError
    from jcor.names import file_stem, unique_names

    if len(trials) > 1 and "{trial}" not in template:
        raise JcorError(
            f"--centres {template}: {len(trials)} trials would write one file; put {{trial}} "
            "in the name, e.g. --centres jc/{trial}.c3d"
        )
    return [Path(template.replace("{trial}", file_stem(n))) for n in unique_names(trials)]


def _rename_map(spec):
    """The ``--rename`` map, checked against jcor's roles; and its file, if it is one."""
    from recon.rename import check_estimate_map, map_file, parse_name_map

    if spec is None:
        return None, None
    name_map = parse_name_map(spec)
    check_estimate_map(name_map)
    return name_map, map_file(spec)


def run(args: argparse.Namespace) -> int:
    from estimate.fingers import (
        DIGIT_NAMES,
        INDEX,
        digit,
        digits_in,
        estimate_fingers,
        parse_digits,
    )
    from estimate.optimize import Bounds, SolverOptions
    from estimate.table import finger_block
    from estimate.trial import EstimateOptions, TrialInputError
    from jcor.errors import JcorError
    from jcor.names import file_stem, unique_names
    from jcor.outputs import OutputSet
    from recon.formats import SUFFIXES, read_trajectory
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
        use_filled=args.use_filled,
        plane=args.plane,
    )
    try:
        selected = None if args.fingers is None else parse_digits(args.fingers)
    except ValueError as exc:
        raise JcorError(str(exc)) from None
    name_map, map_path = _rename_map(args.rename)
    # Unique names: two trial.c3d files from two folders are s01/trial and s02/trial.
    trial_names = unique_names(args.trials)
    # every output is checked before the first trial is read and written together at the end
    outputs = OutputSet("jcor estimate", inputs=[*args.trials, map_path])
    if args.json:
        outputs.file("--json", args.json)
    if args.plot:
        from estimate.plots import plot_paths

        outputs.files_in("--plot", args.plot)
        for name in trial_names:
            for n in selected or sorted(DIGIT_NAMES):
                for figure in plot_paths(args.plot, file_stem(name), n):
                    outputs.file("--plot", figure)
    if args.report:
        from jcor.html_report import report_path

        outputs.files_in("--report", args.report)
        outputs.file("--report", report_path(args.report))
    centres_out = centres_paths(args.centres, args.trials) if args.centres else []
    for path in centres_out:
        outputs.file("--centres", path, suffixes=SUFFIXES)
    with outputs:
        to_lab = {} if name_map is None else name_map.role_to_lab
        to_role = {lab: role for role, lab in to_lab.items()}
        if centres_out:
            from estimate.centres import centre_names, with_empty_centres
            from recon.formats import check_writable
        results, failed, read, fitted = [], [], [], []
        by_digit: dict[int, list] = {}
        by_trial = []
        for k, path in enumerate(args.trials):
            try:
                # all of the file's markers: the fingers it holds, to write beside the
                # centres, and for the map's check that no lab name is renamed onto a marker
                # the file holds
                as_read = read_trajectory(path, convert_units=args.convert_units)
                if name_map is not None:
                    name_map.rename(as_read.markers, str(path))
                roles = [to_role.get(n, n) for n in as_read.markers]
                # no finger complete: the first one asked for (the index finger by default)
                # is tried, and its estimate names the markers missing
                digits = digits_in(roles, selected) or (digit(selected[0] if selected else INDEX),)
                names = tuple(
                    dict.fromkeys([m for d in digits for m in d.markers] + [*options.hand_markers])
                )
                # then the markers used, by the lab's names where the file holds them (a map's
                # other names are ignored): a repeated label among them (two subjects' RWRA)
                # is refused rather than one of them picked
                held = set(as_read.markers)
                lab_names = dict.fromkeys(to_lab[n] if to_lab.get(n) in held else n for n in names)
                wanted = read_trajectory(
                    path, markers=list(lab_names), convert_units=args.convert_units
                )
                if centres_out:  # what the centres file cannot hold is said before the work
                    empty = as_read
                    for d in digits:  # DIP2_JC, PIP2_JC, MCP2_JC, then DIP3_JC, ...
                        empty = with_empty_centres(empty, centre_names(d.markers))
                    check_writable(empty, centres_out[k])
                traj = wanted if name_map is None else name_map.to_roles(wanted)
                traj = traj.select(names)
                if args.max_gap_frames > 0 and options.use_filled:
                    gaps = fill_gaps_spline(
                        traj,
                        max_gap_frames=args.max_gap_frames,
                        fill_tolerance_mm=args.fill_tolerance_mm,
                    )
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
                            "%s: %s %s left empty: %s",
                            path,
                            gap.marker,
                            gap.frames_text(traj.first_frame),
                            gap.reason,
                        )
                finger_failed: dict[int, str] = {}
                per_finger = estimate_fingers(
                    traj, options, digits, name=trial_names[k], failures=finger_failed
                )
                if not per_finger:
                    raise TrialInputError(
                        "; ".join(
                            finger_failed[d.number] for d in digits if d.number in finger_failed
                        )
                    )
                for n, message in finger_failed.items():
                    print(f"jcor estimate: error: {digit(n).title}: {message}", file=sys.stderr)
                    failed.append((f"{path} ({digit(n).name})", message))
            except (JcorError, ValueError, OSError) as exc:
                message = str(exc) if str(path) in str(exc) else f"{path}: {exc}"
                if len(args.trials) == 1 and (
                    args.json or args.plot or args.centres or args.report
                ):
                    message += "; no file was written"
                print(f"jcor estimate: error: {message}", file=sys.stderr)
                failed.append((path, str(exc)))
                continue
            by_trial.append(
                {"name": trial_names[k], "fingers": list(per_finger), "failed": finger_failed}
            )
            for n, r in per_finger.items():
                by_digit.setdefault(n, []).append(r)
            results.extend(per_finger.values())
            fitted.extend([traj] * len(per_finger))  # the trial as fitted, for the 3D view
            if centres_out and per_finger:
                # frames whose centres came from gap-filled markers
                filled = None if traj.filled is None else traj.filled.any(axis=1)
                read.append((as_read, centres_out[k], filled, per_finger))

        if results:
            print(
                f"model: {options.solver.model}, hand: {options.hand}, "
                f"MCP reference: {options.solver.mcp_reference}"
            )
            for n in sorted(by_digit):
                print()
                print(finger_block(digit(n).title, by_digit[n]))
                print_trial_lines(by_digit[n])
        if args.json and results:
            from estimate.report import write_fingers_json

            write_fingers_json(args.json, by_digit, by_trial)
        if args.plot and results:
            from estimate.plots import plot_link_lengths, plot_paths, plot_wrist_frame_trial

            for n, rs in by_digit.items():
                for r in rs:
                    paths = plot_paths(args.plot, file_stem(r.name), n)
                    plot_wrist_frame_trial(r, paths[0])
                    plot_link_lengths(r, paths[1])
        if centres_out and results:
            from estimate.centres import centres_trajectory
            from recon.formats import write_trajectory

            for as_read, target, filled, per_finger in read:
                centres = as_read
                for r in per_finger.values():  # every finger's centres, in digit order
                    names = centre_names(r.finger_markers)
                    centres = centres_trajectory(centres, r, names, filled)
                write_trajectory(target, centres)
        if args.report and results:
            from estimate.html_report import write_estimate_report
            from jcor.html_report import command_text

            write_estimate_report(
                args.report,
                results,
                command=command_text(args),
                inputs=[str(p) for p in (*args.trials, map_path) if p is not None],
                trajectories=fitted,
                failed=[(str(p), why) for p, why in failed],
            )
    for path in outputs.written:
        print(f"wrote {path}")
    return _exit_code(args, failed, results)


def print_trial_lines(results) -> None:
    """Per trial: the flexion ranges, the solver, the frames used and the standard errors."""
    for r in results:
        flex = ", ".join(f"{v:.0f}°" for v in r.flexion_range_deg)
        conv = "converged" if r.converged else f"NOT converged ({r.message})"
        errors = ""
        if r.uncertainty is not None:
            u = r.uncertainty
            tau = round(u.correlation_frames)
            errors = (
                f"; standard errors from {u.blocks} blocks of {u.block_frames} frames "
                f"(the residuals' correlation time: {tau} frame{'s' if tau != 1 else ''})"
            )
        print(
            f"{r.name}: flexion range DIP/PIP/MCP {flex}; {conv} in {r.iterations} "
            f"evaluations; {r.used_text} (of {r.used.size}){errors}"
        )


def _exit_code(args, failed, results) -> int:
    if failed and len(args.trials) == 1:
        return 1  # its one line is printed
    if failed:
        wrote_none = (args.json or args.plot or args.centres) and not results
        nothing = "; no file was written" if wrote_none else ""
        print(
            f"{len(failed)} of {len(args.trials)} trials failed and are not in the "
            f"output: {', '.join(str(p) for p, _ in failed)}{nothing}"
        )
        return 1
    return 0
