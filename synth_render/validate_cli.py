"""``jcor validate SCENE.toml -o DIR``: the whole chain on a synthetic scene, against truth."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_common(parser: argparse.ArgumentParser, *, trials: int) -> None:
    parser.add_argument(
        "--trials",
        type=int,
        default=trials,
        metavar="N",
        help=f"flexion trials of the one subject (default: {trials})",
    )
    parser.add_argument(
        "--calibration",
        choices=("wand", "board"),
        default="wand",
        help="wand: board intrinsics, then the wand (default); board: board only",
    )
    parser.add_argument(
        "--centroid-fit",
        choices=("weighted", "circle", "ellipse"),
        default="weighted",
        help="blob centroid for the trials: weighted (default, whole markers) "
        "or circle/ellipse (robust to markers the skin half hides)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", type=Path, metavar="SCENE", help="scene TOML (jcor render's)")
    parser.add_argument(
        "-o",
        "--output",
        type=Path,
        required=True,
        metavar="DIR",
        help="output folder (renders, rigs, tracks, report.md, validation.json)",
    )
    add_common(parser, trials=5)


def print_summary(validation) -> None:
    from synth_render.validation_report import comparison_table, diagnosis, stage_summary

    print(comparison_table(validation, "consistent"))
    print()
    print(comparison_table(validation, "paper"))
    print()
    for row in stage_summary(validation):
        verdict = {True: "met", False: "MISSED", None: "reported"}[row["met"]]
        target = "" if row["target"] is None else f" (target ≤ {row['target']:g})"
        print(f"{row['stage']:<42} {row['value']:8.3f} {row['unit']:<3}{target:<16} {verdict}")
    print(diagnosis(validation))


def run_and_report(scene, source: str, out: Path, args) -> int:
    from synth_render.validate import ValidationOptions, run_validation
    from synth_render.validation_report import write_report

    options = ValidationOptions(
        n_trials=args.trials,
        calibration=args.calibration,
        centroid_fit=args.centroid_fit,
        progress=not args.no_progress,
    )
    validation = run_validation(scene, out, options, scene_source=source)
    written = write_report(validation)
    print_summary(validation)
    print(f"report: {written[-2]}  ({len(written)} files in {out})")
    return 0


def run(args: argparse.Namespace) -> int:
    from synth_render.scene import load_scene

    return run_and_report(load_scene(args.scene), str(args.scene), args.output, args)
