"""A Meshcat server whose every listener is on one address (127.0.0.1 by default).

meshcat's own server binds its ZeroMQ socket to 127.0.0.1 but its web server to every
interface. This one is meshcat's ``ZMQWebSocketBridge`` with the web server's ``listen``
given the address too. Run as ``python -m powervalve.apps.meshcat_server [--host H]``; it
prints ``zmq_url=…`` and ``web_url=…`` like meshcat's, so a ``meshcat.Visualizer`` can
connect to it. :func:`start` launches it and returns the process and both URLs.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from typing import Any

LOOPBACK = "127.0.0.1"


def start(host: str = LOOPBACK, timeout: float = 30.0) -> tuple[subprocess.Popen[bytes], str, str]:
    """Start the server in a subprocess; (process, zmq_url, web_url).

    Raises:
        RuntimeError: The server exited before it printed its URLs.
    """
    proc = subprocess.Popen(
        [sys.executable, "-u", "-m", "powervalve.apps.meshcat_server", "--host", host],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    urls: dict[str, str] = {}
    if proc.stdout is None:  # pragma: no cover - Popen with PIPE gives a pipe
        raise RuntimeError("the Meshcat server has no output pipe")
    while len(urls) < 2:
        line = proc.stdout.readline().decode("utf-8").strip()
        if not line and proc.poll() is not None:
            err = proc.stderr.read().decode("utf-8") if proc.stderr else ""
            raise RuntimeError(
                f"the Meshcat server exited ({proc.returncode}): {err.strip()[-300:]}"
            )
        for key in ("zmq_url", "web_url"):
            if line.startswith(key + "="):
                urls[key] = line.split("=", 1)[1]
    return proc, urls["zmq_url"], urls["web_url"]


def stop(proc: subprocess.Popen[bytes]) -> None:
    """Stop the server and reap it."""
    if proc.poll() is None:
        proc.kill()
    proc.wait()


def _bridge(host: str) -> Any:
    from meshcat.servers.zmqserver import ZMQWebSocketBridge

    class LoopbackBridge(ZMQWebSocketBridge):  # type: ignore[misc]
        def make_app(self) -> Any:
            app = super().make_app()
            listen = app.listen
            app.listen = lambda port, **kw: listen(port, address=self.host, **kw)
            return app

    return LoopbackBridge(host=host)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="Meshcat server bound to one address")
    parser.add_argument(
        "--host", default=LOOPBACK, help="address of every listener (default 127.0.0.1)"
    )
    args = parser.parse_args(argv)
    bridge = _bridge(args.host)
    print(f"zmq_url={bridge.zmq_url}")
    print(f"web_url={bridge.web_url}")
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":  # pragma: no cover
    main()
