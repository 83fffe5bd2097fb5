"""``rampgis serve``: an inventory as OGC API – Features, with its web map at ``/``."""

from __future__ import annotations

import logging
from pathlib import Path

import typer

from rampgis.errors import RampgisError

__all__ = ["register", "serve_command"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())


def serve_command(
    gpkg: Path = typer.Argument(..., metavar="RAMPS.gpkg",
                                help="An inventory written by rampgis assess."),
    host: str = typer.Option("127.0.0.1", "--host",
                             help="Address to bind. The default serves this machine only; "
                                  "0.0.0.0 serves the network."),
    port: int = typer.Option(5000, "--port", help="TCP port."),
    page_size: int = typer.Option(100, "--page-size", min=1,
                                  help="Features per page when a request gives no limit."),
) -> None:
    """Serve the inventory read-only as OGC API – Features (pygeoapi) and a web map.

    Collections: ramps, corners, measure_lines, detections, tiles (and field_visits
    when present), with property filters (?status=non_compliant), bbox in lon/lat,
    paging (limit, offset) and GeoJSON. The web map is at /. QGIS, ArcGIS and web GIS
    portals add it as an "OGC API - Features" (WFS 3) connection to the printed URL.

    It binds to 127.0.0.1: only this machine can reach it. To share it on a trusted
    network give --host 0.0.0.0; for anything wider put it behind a reverse proxy
    (nginx, Caddy) that adds TLS and authentication.
    """
    from rampgis.serve.app import serve

    url = f"http://{host}:{port}/"
    typer.echo(f"serving {gpkg} at {url} (collections: {url}collections); Ctrl-C stops",
               err=True)
    if host in ("127.0.0.1", "localhost", "::1"):
        typer.echo("only this machine can connect; --host 0.0.0.0 serves the network",
                   err=True)
    try:
        serve(gpkg, host=host, port=port, page_size=page_size)
    except RampgisError as exc:
        typer.secho(f"error: {exc}", err=True, fg="red")
        raise typer.Exit(code=2) from None


def register(app: typer.Typer) -> None:
    """Add the ``serve`` subcommand to *app*."""
    app.command("serve")(serve_command)
