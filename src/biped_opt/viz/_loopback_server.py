"""Meshcat server bound to the loopback interface only.

meshcat-python's ``ZMQWebSocketBridge`` binds its ZeroMQ socket to ``tcp://127.0.0.1`` but starts
its tornado HTTP/WebSocket server with ``app.listen(port)``, which listens on every interface.
This entry point runs the same bridge with the HTTP server forced onto 127.0.0.1.  It prints the
same two lines as meshcat's server (``zmq_url=...``, ``web_url=...``) and then serves forever.

Run as ``python -m biped_opt.viz._loopback_server``.
"""

from __future__ import annotations

import functools

from meshcat.servers.zmqserver import ZMQWebSocketBridge

LOOPBACK = "127.0.0.1"


class LoopbackBridge(ZMQWebSocketBridge):
    """Meshcat's ZeroMQ-to-WebSocket bridge listening on 127.0.0.1 only."""

    def make_app(self):  # noqa: D102 - same as the base class, with listen() pinned to loopback
        app = super().make_app()
        app.listen = functools.partial(app.listen, address=LOOPBACK)
        return app


def main() -> None:
    """Start the bridge, print its URLs and serve until killed."""
    bridge = LoopbackBridge(host=LOOPBACK)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    main()
