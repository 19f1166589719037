"""The browser app of ``toponav serve``: draw or upload a map, name places, watch the robot live.

Needs the ``web`` extra (FastAPI, uvicorn). :func:`toponav.web.app.create_app` builds the
FastAPI app; :mod:`toponav.web.service` holds maps and runs; :mod:`toponav.web.uploads` checks
uploaded images. See docs/app.md.
"""
