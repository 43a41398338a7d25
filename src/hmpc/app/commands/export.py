"""``hmpc export DIR``: a run directory as GeoJSON, CZML or CSV (:mod:`hmpc.io.export`)."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

EXIT_USAGE = 2
_SUFFIX = {"geojson": ".geojson", "czml": ".czml"}


def register(subparsers: Any) -> None:
    """Add the ``export`` subcommand."""
    p = subparsers.add_parser(
        "export", help="export a run as GeoJSON, CZML (Cesium) or CSV",
        description=(
            "Convert a run directory written by hmpc run.  geojson: an RFC 7946 "
            "FeatureCollection ([lon, lat], WGS84): UAV tracks (LineStrings with times_s), "
            "zones, emitter truth and final estimates (Points) and their 95 % error "
            "ellipses (Polygons), each with a 'kind' property.  czml: a Cesium document, "
            "time-tagged positions from --epoch.  csv: the four tables uavs, emitters, "
            "tracks and detections as NAME.csv, each header with its unit (t_s, x_m, "
            "bearing_rad; ids and flags bare), and with an origin lat_deg/lon_deg beside "
            "every position and course_deg (from north, clockwise) beside heading_rad.  The "
            "geodetic formats place the local plane at the scenario's origin; a run without "
            "one needs --origin.  Heights are 0."),
        epilog="exit codes: 0 written; 2 bad DIR, argument, or no origin",
    )
    p.add_argument("dir", type=Path, help="a run directory written by hmpc run")
    p.add_argument("--format", choices=("geojson", "czml", "csv"), default="geojson",
                   help="output format (default: geojson)")
    p.add_argument("--out", type=Path, default=None, metavar="PATH",
                   help="output file (geojson, czml; default DIR/export.geojson, "
                        "DIR/export.czml) or folder (csv, created if missing, its "
                        "uavs/emitters/tracks/detections.csv replaced; default DIR/export); "
                        "written under a temporary name and renamed")
    p.add_argument("--origin", default=None, metavar="LAT,LON",
                   help="tangent point of the run's local plane, deg (x east, y north); "
                        "needed for geojson and czml when the scenario has no origin (csv: "
                        "adds the lat/lon columns), and must agree with it when it has one")
    p.add_argument("--epoch", default=None, metavar="TIME",
                   help="czml: the ISO 8601 UTC time of the run's t = 0 (default: the "
                        "scenario's epoch; without one a placeholder, 2026-01-01T00:00:00Z, "
                        "and the export says so)")
    p.add_argument("--bearing-lines", action="store_true",
                   help="geojson: also every detection's line of bearing (a LineString from "
                        "the detecting UAV along the measured bearing to the detection range)")
    p.set_defaults(func=run)


def _error(message: str) -> int:
    print(f"hmpc: error: {message}", file=sys.stderr)
    return EXIT_USAGE


def parse_origin(text: str) -> tuple[float, float, float]:
    """``LAT,LON`` in degrees as (lat_deg, lon_deg, 0.0).

    Raises
    ------
    ValueError
        Not two finite numbers, or out of [-90, 90] x [-180, 180].
    """
    parts = [p.strip() for p in text.split(",")]
    try:
        lat, lon = (float(p) for p in parts)
    except ValueError:
        raise ValueError(f"--origin: expected LAT,LON in degrees, e.g. 51.2,-1.9 (got "
                         f"{text!r})") from None
    if not (math.isfinite(lat) and -90 <= lat <= 90):
        raise ValueError(f"--origin: latitude {lat} outside [-90, 90]")
    if not (math.isfinite(lon) and -180 <= lon <= 180):
        raise ValueError(f"--origin: longitude {lon} outside [-180, 180]")
    return lat, lon, 0.0


def write_text_atomic(path: Path, text: str) -> None:
    """``text`` into ``path`` via a temporary file beside it, renamed (never half-written)."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def run(args: argparse.Namespace) -> int:
    """Write the export; returns the exit code."""
    from hmpc.io.export import (
        DEFAULT_EPOCH,
        RunDirError,
        parse_epoch,
        read_run_dir,
        to_czml,
        to_geojson,
        write_csv,
    )

    try:
        parse_epoch(args.epoch or DEFAULT_EPOCH)
    except ValueError as err:  # names --epoch
        return _error(str(err))
    if args.epoch is not None and args.format != "czml":
        return _error("--epoch: only for --format czml")
    given = None
    if args.origin is not None:
        try:
            given = parse_origin(args.origin)
        except ValueError as err:
            return _error(str(err))
    try:
        data = read_run_dir(args.dir)
    except RunDirError as err:
        return _error(str(err))
    origin = data.origin()
    if origin is not None and given is not None and (
            abs(origin[0] - given[0]) > 1e-9 or abs(origin[1] - given[1]) > 1e-9):
        return _error(f"--origin: {given[0]},{given[1]} disagrees with the scenario's origin "
                      f"{origin[0]},{origin[1]}; leave --origin out")
    if args.format == "csv":
        folder = args.out or args.dir / "export"
        if folder.exists() and not folder.is_dir():
            return _error(f"--out: {folder} is a file; csv writes a folder")
        try:
            paths = write_csv(data, folder, origin or given)
        except OSError as err:
            return _error(f"--out: cannot write {folder} ({err})")
        print(f"export: {', '.join(p.name for p in paths)} in {folder}")
        return 0
    if origin is None and given is None:
        return _error(f"{args.dir}: the scenario has no origin; --format {args.format} needs "
                      "--origin LAT,LON (the tangent point of its local plane, deg)")
    origin = origin or given
    assert origin is not None
    out: Path = args.out or args.dir / f"export{_SUFFIX[args.format]}"
    if out.is_dir():
        return _error(f"--out: {out} is a directory; {args.format} writes a file")
    if not out.parent.is_dir():
        return _error(f"--out: {out.parent} is not a directory")
    note = None
    if args.format == "czml":
        given_epoch = args.epoch or data.scenario.get("epoch")
        if given_epoch is None:
            note = (f"The scenario gives no epoch and none was given (--epoch): times run "
                    f"from a placeholder, {DEFAULT_EPOCH}, not from when the run happened.")
            print(f"export: {note}", file=sys.stderr)
        epoch = parse_epoch(given_epoch or DEFAULT_EPOCH)
    doc = (to_geojson(data, origin, bearing_lines=args.bearing_lines)
           if args.format == "geojson"
           else to_czml(data, origin, epoch, note))
    try:
        write_text_atomic(out, json.dumps(doc, separators=(",", ":")) + "\n")
    except OSError as err:
        return _error(f"--out: cannot write {out} ({err})")
    print(f"export: {out}")
    return 0
