"""ASGI middleware capping request body size (413 problem), by Content-Length or streamed."""

from __future__ import annotations

from starlette.exceptions import HTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from app.errors import send_problem


class BodySizeLimit:
    """Refuse bodies above ``max_bytes`` by Content-Length or while streaming (chunked)."""

    def __init__(self, app: ASGIApp, max_bytes: int) -> None:
        self.app = app
        self.max_bytes = max_bytes

    def _detail(self) -> str:
        return f"request body above the allowed {self.max_bytes} bytes"

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        for name, value in scope["headers"]:
            if name == b"content-length" and (not value.isdigit() or int(value) > self.max_bytes):
                await send_problem(send, scope, 413, "payload_too_large", self._detail(),
                                   [(b"connection", b"close")])
                return
        seen = 0

        async def counting_receive() -> Message:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.max_bytes:
                    raise BodyTooLarge(self._detail())
            return message

        await self.app(scope, counting_receive, send)


class BodyTooLarge(HTTPException):
    """Raised inside ``receive`` when a streamed body passes the cap: an HTTP exception, so
    FastAPI's body parsing passes it on (it turns any other exception into a 400) and the
    app's handler answers 413, closing the connection (the rest of the body is unread)."""

    def __init__(self, detail: str) -> None:
        super().__init__(413, detail, headers={"Connection": "close"})
