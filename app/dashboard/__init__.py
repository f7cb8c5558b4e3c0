"""The engineer's dashboard: read-only pages under /dashboard, rendered on the server
(Jinja2 templates, SVG charts) from the same service functions as the /v1 API, with every
asset served by the app itself (docs/dashboard.md)."""

from app.dashboard.routes import router

__all__ = ["router"]
