"""The server of ``rampgis serve``: pygeoapi's application, the web map at ``/``.

:func:`make_app` writes the generated configuration (:mod:`rampgis.serve.config`) into
a work folder, points pygeoapi at it (``PYGEOAPI_CONFIG`` / ``PYGEOAPI_OPENAPI``, read
when its Flask application is first imported, so one process serves one inventory) and
wraps that application: a browser asking for ``/`` (HTML) gets the self-contained web
map of the inventory, everything else — ``/?f=json``, ``/collections``, items, queries,
``/openapi`` — is pygeoapi's. Only ``GET``, ``HEAD`` and ``OPTIONS`` are let through.
"""

from __future__ import annotations

import errno
import logging
import os
import socket
from pathlib import Path

from rampgis.errors import OutputError, RampgisError

__all__ = ["make_app", "check_port", "serve", "READ_METHODS"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: HTTP methods the server answers; any other is refused with 405.
READ_METHODS: frozenset[str] = frozenset({"GET", "HEAD", "OPTIONS"})

_MAP_PATHS = ("/", "/index.html", "/map.html")


def check_port(host: str, port: int) -> None:
    """Raise :class:`OutputError` naming *host*:*port* when it cannot be bound."""
    if not 0 < int(port) < 65536:
        raise OutputError(f"port {port} is not a TCP port (1-65535)")
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        try:
            s.bind((host, int(port)))
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise OutputError(f"port {port} on {host} is in use; choose another with "
                                  "--port") from None
            raise OutputError(f"cannot listen on {host}:{port}: {exc.strerror or exc}") from None


def _build_map(gpkg: Path, out: Path) -> Path | None:
    try:
        from rampgis.webmap.build import build_map
    except ImportError:  # pragma: no cover - the web map ships with rampgis
        return None
    return build_map(gpkg, out)


def _is_html(environ) -> bool:
    from urllib.parse import parse_qs

    query = parse_qs(environ.get("QUERY_STRING", ""))
    if "f" in query:
        return query["f"][0].lower() == "html"
    return "text/html" in environ.get("HTTP_ACCEPT", "")


def make_app(gpkg: str | Path, workdir: str | Path, *, host: str = "127.0.0.1",
             port: int = 5000, url: str | None = None, page_size: int = 100):
    """The WSGI application serving *gpkg* (configuration and map under *workdir*)."""
    import importlib

    from rampgis.serve.config import pygeoapi_config, write_config

    gpkg = Path(gpkg).resolve()
    workdir = Path(workdir)
    cfg, oas = write_config(pygeoapi_config(gpkg, host=host, port=port, url=url,
                                            page_size=page_size), workdir)
    map_html = _build_map(gpkg, workdir / "map.html")
    import sys

    if "pygeoapi.flask_app" in sys.modules and \
            os.environ.get("PYGEOAPI_CONFIG") != str(cfg):
        raise RampgisError("pygeoapi already serves another configuration in this "
                           "process; start one server per process")
    os.environ["PYGEOAPI_CONFIG"] = str(cfg)
    os.environ["PYGEOAPI_OPENAPI"] = str(oas)
    flask_app = importlib.import_module("pygeoapi.flask_app")
    ogc = flask_app.APP
    page = map_html.read_bytes() if map_html is not None else (
        b"<!doctype html><title>rampgis</title><a href='/collections'>collections</a>")

    def app(environ, start_response):
        method = environ.get("REQUEST_METHOD", "GET").upper()
        if method not in READ_METHODS:
            body = b'{"code": "MethodNotAllowed", "description": "read-only server"}'
            start_response("405 Method Not Allowed", [
                ("Content-Type", "application/json"), ("Allow", "GET, HEAD, OPTIONS"),
                ("Content-Length", str(len(body)))])
            return [body]
        if environ.get("PATH_INFO", "/") in _MAP_PATHS and (
                environ.get("PATH_INFO") != "/" or _is_html(environ)):
            start_response("200 OK", [("Content-Type", "text/html; charset=utf-8"),
                                      ("Content-Length", str(len(page)))])
            return [page] if method != "HEAD" else [b""]
        return ogc(environ, start_response)

    app.ogc = ogc  # type: ignore[attr-defined]
    return app


def serve(gpkg: str | Path, *, host: str = "127.0.0.1", port: int = 5000,
          workdir: str | Path | None = None, page_size: int = 100) -> None:
    """Serve *gpkg* until interrupted (Ctrl-C).

    Raises
    ------
    GeoPackageError
        If *gpkg* is not a rampgis inventory.
    OutputError
        If the port is in use or cannot be bound.
    """
    import tempfile

    from werkzeug.serving import run_simple

    from rampgis.gis.read import validate

    validate(gpkg, layers=("ramps",))  # before the port: the file is the likelier mistake
    check_port(host, port)
    with tempfile.TemporaryDirectory(prefix="rampgis-serve-") as tmp:
        app = make_app(gpkg, workdir or tmp, host=host, port=port, page_size=page_size)
        log.info("serving %s on http://%s:%d", gpkg, host, port)
        run_simple(host, int(port), app, threaded=True, use_reloader=False,
                   use_debugger=False)
