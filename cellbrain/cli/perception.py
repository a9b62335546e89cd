"""``cellbrain perception calibrate|run``: colours from rendered frames, and camera perception
alone on any frame source (the tool a user points at their own camera first)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from ..arguments import whole_number
from ..errors import CellbrainError
from ..files import check_output_file


def add_parser(sub: Any, parser_class: type[argparse.ArgumentParser]) -> None:
    """Add ``perception`` with ``calibrate`` and ``run``."""
    per = sub.add_parser("perception", help="camera perception tools")
    psub = per.add_subparsers(dest="perception_command", required=True, parser_class=parser_class)
    c = psub.add_parser(
        "calibrate",
        help="calibrate the palette's colours from rendered frames and write them into a layout file",
        description=(
            "Renders the layout's palette under the calibration light and six random lights with "
            "sensor noise, fits each colour (lab: its mean and covariance in CIE Lab; hsv: the thesis's "
            "ranges) and measures every pair's overlap; refuses only pairs that overlap. The other "
            "method's section of the layout is kept."
        ),
    )
    c.add_argument(
        "--layout", metavar="FILE", help="cell layout to calibrate (updated unless --out is given)"
    )
    c.add_argument(
        "--out", metavar="FILE", help="write the calibrated layout here (default: --layout itself)"
    )
    c.add_argument(
        "--flags", metavar="F", help="flag file whose colours are calibrated (default: the packaged one)"
    )
    c.add_argument(
        "--method",
        choices=("lab", "hsv"),
        default="lab",
        help="lab: most likely colour in CIE Lab within a reject distance (default); hsv: the thesis's",
    )
    c.add_argument("--dry-run", action="store_true", help="print the section, write nothing")
    c.set_defaults(func=cmd_calibrate)

    r = psub.add_parser(
        "run",
        help="run camera perception alone on a frame source and print its observations",
        description=(
            "Reads frames from SOURCE (a folder of recorded frames from `simulate --record DIR "
            "--frames`, a video file, opencv:N for camera device N, or realsense) and prints one "
            "observation per frame: t, stock, hovers, user_side, hand, hand_t, uncertain, in_hand."
        ),
    )
    r.add_argument("--source", required=True, metavar="SOURCE", help="DIR | VIDEO | opencv:N | realsense")
    r.add_argument("--layout", metavar="FILE", help="calibrated cell layout (default: the packaged one)")
    r.add_argument("--flags", metavar="F", help="flag file (default: the packaged one)")
    r.add_argument(
        "--camera",
        metavar="FILE",
        help="camera file (intrinsics and pose) for a video, USB camera or RealSense "
        "(default: the layout's 'top' camera)",
    )
    r.add_argument("--frames", type=whole_number(1), metavar="N", help="stop after N frames")
    r.add_argument("--json", action="store_true", help="one JSON document per line")
    r.set_defaults(func=cmd_run)


def cmd_calibrate(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from ..assets import asset, default_flags_path
    from ..flags import load_flags
    from ..layout import load_layout
    from ..sim.calibrate import calibrate_layout, render_section, write_colours

    if not (args.layout or args.out or args.dry_run):
        raise CellbrainError(
            "give --layout FILE to calibrate and update that layout, or --out FILE to write a "
            "calibrated copy of the packaged layout (the installed package is never edited)"
        )
    path = Path(args.layout) if args.layout else asset("sim", "cell.yaml")
    if args.out and not args.dry_run:
        check_output_file(args.out, "--out")
    layout = load_layout(path)
    flags = load_flags(args.flags or default_flags_path())
    cal = calibrate_layout(layout, flags, args.method)
    old = layout.perception
    kept = replace(cal.colours, lab=cal.colours.lab or old.lab, hsv=cal.colours.hsv or old.hsv)
    if kept.method == "hsv" and old.lab and set(old.lab) != set(kept.hsv):
        kept = replace(kept, lab={})  # Lab colours of another palette would mislead
    if kept.method == "lab" and old.hsv and set(old.hsv) != set(kept.lab):
        kept = replace(kept, hsv={})
    for p in cal.pairs[:3]:
        print(
            f"closest pair {p.a}/{p.b}: {p.overlap:.1%} of {p.a!r} pixels taken for {p.b!r}, "
            f"ΔE {p.delta_e:.1f}",
            file=sys.stderr,
        )
    if args.dry_run:
        sys.stdout.write(render_section(kept))
        return 0
    out = Path(args.out) if args.out else path
    write_colours(path, kept, out)
    print(f"wrote {args.method} colours for {len(kept.colours)} colours to {out}", file=sys.stderr)
    return 0


def camera_source(args: argparse.Namespace, layout: Any, clock: Any = None) -> Any:
    """The source ``--source`` names, its camera described by ``--camera FILE`` or the layout's
    ``top`` camera; live cameras stamp their frames with ``clock``."""
    from ..vision.description import load_cameras
    from ..vision.sources import open_source

    camera = layout.cameras.get("top")
    if args.camera:
        cams = load_cameras(args.camera)
        if "top" not in cams:
            raise CellbrainError(f"{args.camera}: the camera file needs a camera named 'top'")
        camera = cams["top"]
    return open_source(args.source, camera, clock=clock)


def cmd_run(args: argparse.Namespace) -> int:
    from ..assets import default_flags_path
    from ..flags import load_flags
    from ..layout import load_layout
    from ..vision.perception import CameraPerception, EndOfFrames
    from ..vision.recording import observation_record

    layout = load_layout(args.layout)
    flags = load_flags(args.flags or default_flags_path())
    source = camera_source(args, layout)
    perception = CameraPerception(layout, flags, source)
    frames, hovers = 0, []
    try:
        while args.frames is None or frames < args.frames:
            try:
                obs = perception.observe()
            except EndOfFrames:
                break
            frames += 1
            rec = observation_record(obs)
            hovers += rec["hovers"]
            if args.json:
                print(json.dumps(rec, sort_keys=True), flush=True)
            else:
                hand = "unseen" if obs.hand is None else "(" + ", ".join(f"{c:.2f}" for c in obs.hand) + ")"
                events = f" hovers {','.join(rec['hovers'])}" if rec["hovers"] else ""
                print(
                    f"t {obs.t:7.2f}  side {obs.user_side}  hand {hand}  stock {rec['stock']}{events}",
                    flush=True,
                )
    except KeyboardInterrupt:
        print(f"cellbrain: interrupted after {frames} frames", file=sys.stderr)
        return 130
    finally:
        close = getattr(source, "close", None)
        if close is not None:
            close()
    if frames == 0:
        raise CellbrainError(f"--source {args.source}: no frames")
    print(f"{frames} frames, {len(hovers)} hovers: {' '.join(hovers) or '-'}", file=sys.stderr)
    return 0
