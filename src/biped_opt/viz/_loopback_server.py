"""Meshcat server bound to the loopback interface only.

meshcat-python's ``ZMQWebSocketBridge`` binds its ZeroMQ socket to ``tcp://127.0.0.1`` but starts
its tornado HTTP/WebSocket server with ``app.listen(port)``, which listens on every interface.
This entry point runs the same bridge with the HTTP server forced onto 127.0.0.1.  It prints the
same two lines as meshcat's server (``zmq_url=...``, ``web_url=...``) and then serves until it
receives SIGTERM, SIGINT or SIGHUP, or, when started with the id of a parent process, until that
process is gone (so that a viewer killed by any signal never leaves its server behind).

Run as ``python -m biped_opt.viz._loopback_server [PARENT_PID]``.
"""

from __future__ import annotations

import functools
import os
import signal
import sys
import threading
import time

from meshcat.servers.zmqserver import ZMQWebSocketBridge

LOOPBACK = "127.0.0.1"
PARENT_POLL_S = 0.5
"""How often [s] the server checks that its parent process is still alive."""


class LoopbackBridge(ZMQWebSocketBridge):
    """Meshcat's ZeroMQ-to-WebSocket bridge listening on 127.0.0.1 only."""

    def make_app(self):  # noqa: D102 - same as the base class, with listen() pinned to loopback
        app = super().make_app()
        app.listen = functools.partial(app.listen, address=LOOPBACK)
        return app


def _watch_parent(parent: int) -> None:
    while True:
        time.sleep(PARENT_POLL_S)
        if os.getppid() != parent:
            os._exit(0)


def _exit_on(signum, frame) -> None:  # noqa: ARG001 - signal handler signature
    os._exit(0)


def main(argv: list[str] | None = None) -> None:
    """Start the bridge, print its URLs and serve until stopped (see the module docstring)."""
    argv = sys.argv[1:] if argv is None else argv
    for name in ("SIGTERM", "SIGINT", "SIGHUP"):
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), _exit_on)
    if argv:
        threading.Thread(target=_watch_parent, args=(int(argv[0]),), daemon=True).start()
    bridge = LoopbackBridge(host=LOOPBACK)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    bridge.run()


if __name__ == "__main__":
    main()
