"""``rampgis plan``: the ramps that need a field visit, grouped into days and routed."""

from __future__ import annotations

import logging
from pathlib import Path

import typer

from rampgis.errors import RampgisError

__all__ = ["register", "plan_command"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

_HELP = """Plan field visits: every ramp that needs one, grouped into days, each day routed.

The ramps whose status is non_compliant, review or qc_failed (--status to choose) are
visited exactly once. OR-Tools' routing solver groups them into days and orders each
day: every day starts and ends at --start, visits at most --per-day ramps and lasts at
most --hours-per-day (--minutes-per-ramp at each ramp, driving at --speed-kmh on
straight-line distances in the ramps' projected CRS times --detour-factor). It uses as
few days as it can, then the shortest total distance.

Writes the layers field_visits (a point per visit: ramp_id, visit_order, day,
features_to_check = failed, review and unmeasured features, every feature for
qc_failed, and status, dist_from_prev_m, time_from_prev_min, arrive_min, lon, lat) and
field_routes (a line per day: day, n_ramps, length_m, duration_min) to -o, a new
GeoPackage; -o equal to the input writes the two layers into the inventory itself.

Examples:

  rampgis plan ramps.gpkg --start -121.7405,38.5449 -o visits.gpkg --gpx visits.gpx

  rampgis plan ramps.gpkg --start -121.74,38.54 --per-day 20 --status non_compliant -o v.gpkg
"""


def plan_command(
    ramps: Path = typer.Argument(..., metavar="RAMPS.gpkg", show_default=False,
                                 help="A rampgis inventory GeoPackage (layer ramps)."),
    start: str = typer.Option(..., "--start", metavar="LON,LAT", show_default=False,
                              help="Where each day starts and ends, WGS84 degrees, "
                                   "e.g. -121.7405,38.5449."),
    out: Path = typer.Option(..., "--out", "-o", metavar="VISITS.gpkg", show_default=False,
                             help="Output GeoPackage (layers field_visits, field_routes); "
                                  "the input itself adds the layers to it."),
    per_day: int = typer.Option(25, "--per-day", help="Most ramps visited in a day."),
    hours_per_day: float = typer.Option(7.0, "--hours-per-day",
                                        help="Longest day, start to start, hours."),
    minutes_per_ramp: float = typer.Option(15.0, "--minutes-per-ramp",
                                           help="Time spent at each ramp, minutes."),
    speed_kmh: float = typer.Option(25.0, "--speed-kmh", help="Average driving speed, km/h."),
    detour_factor: float = typer.Option(
        1.3, "--detour-factor",
        help="Driving over straight-line distance (1.3: a street grid's average 4/pi, "
             "rounded up)."),
    balance_penalty_m: float = typer.Option(
        500.0, "--balance-penalty-m", min=0.0,
        help="Metres of driving worth one ramp of evener days (0: fewest days and shortest "
             "routes, however uneven)."),
    status: str | None = typer.Option(
        None, "--status", metavar="STATUS,...",
        help="Statuses that need a visit, comma-separated, from compliant, non_compliant, "
             "review, qc_failed [default: non_compliant,review,qc_failed]."),
    gpx: Path | None = typer.Option(None, "--gpx", metavar="VISITS.gpx",
                                    help="Also write GPX 1.1: a waypoint per ramp, a route "
                                         "'Day N' per day."),
    csv_path: Path | None = typer.Option(None, "--csv", metavar="VISITS.csv",
                                         help="Also write one CSV row per visit."),
    png: Path | None = typer.Option(None, "--png", metavar="MAP.png",
                                    help="Also draw the days' routes on a map."),
    time_limit_s: float | None = typer.Option(
        None, "--time-limit-s", metavar="SECONDS",
        help="Solver time for each number of days tried [default: 0.05 s per ramp, "
             "2 to 60 s]."),
) -> None:
    from rampgis.plan import draw_plan, parse_lonlat, parse_statuses, plan_file

    try:
        lonlat = parse_lonlat(start)
        statuses = parse_statuses(status)
        result = plan_file(ramps, lonlat, out, gpx=gpx, csv_path=csv_path,
                           per_day=per_day, hours_per_day=hours_per_day,
                           minutes_per_ramp=minutes_per_ramp, speed_kmh=speed_kmh,
                           detour_factor=detour_factor, statuses=statuses,
                           time_limit_s=time_limit_s, balance_penalty_m=balance_penalty_m)
        if png is not None:
            from rampgis.gis.read import read_ramps

            draw_plan(result, png, ramps=read_ramps(ramps))
    except RampgisError as exc:
        typer.secho(f"error: {exc}", err=True, fg="red")
        raise typer.Exit(code=2) from None
    for line in result.lines():
        typer.echo(line)
    written = [str(p) for p in (out, gpx, csv_path, png) if p is not None]
    typer.echo(f"-> {', '.join(written)}", err=True)


def register(app: typer.Typer) -> None:
    """Add the ``plan`` command to *app*."""
    app.command("plan", help=_HELP)(plan_command)
