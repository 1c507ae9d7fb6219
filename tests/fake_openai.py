"""A fake local OpenAI-compatible chat endpoint for the VLM labeller and judge tests (never the network)."""

from __future__ import annotations

import contextlib
import json
import threading
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, HTTPServer


class FakeChat(BaseHTTPRequestHandler):
    """Answers each POST with the next of ``replies`` (then ``default``) and records the request bodies."""

    replies: list[str] = []
    bodies: list[dict] = []
    default = "{}"

    def do_POST(self):
        body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
        type(self).bodies.append(body)
        content = type(self).replies.pop(0) if type(self).replies else type(self).default
        out = json.dumps({"choices": [{"message": {"role": "assistant", "content": content}}]}).encode()
        self.send_response(200)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(out)))
        self.end_headers()
        self.wfile.write(out)

    def log_message(self, *a):
        pass


@contextlib.contextmanager
def serve_fake_chat() -> Iterator[str]:
    """Start a fresh server (state reset); yields its base URL (``http://127.0.0.1:PORT/v1``)."""
    srv = HTTPServer(("127.0.0.1", 0), FakeChat)
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    FakeChat.replies, FakeChat.bodies, FakeChat.default = [], [], "{}"
    try:
        yield f"http://127.0.0.1:{srv.server_address[1]}/v1"
    finally:
        srv.shutdown()
        srv.server_close()
