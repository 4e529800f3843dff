"""``anybody-studio``: serve the live G1 in the browser.

anybody-studio [--checkpoint BUNDLE] [--motions DIR] [--host 127.0.0.1] [--port 8080] [--api-port 8000 | --no-api]
"""

from __future__ import annotations

import logging
import signal
import sys

import tyro

from anybody_studio.server.app import StudioApp, StudioConfig, StudioError

LOCAL_HOSTS = ("127.0.0.1", "localhost", "::1")


def stop_on_signals(app) -> None:
    """Ctrl+C or SIGTERM stops ``app`` cleanly; a second one ends the process at once."""

    def on_signal(signum, frame) -> None:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_DFL)
        app.request_stop()  # no lock, no print: this runs on the loop's thread, wherever it was

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)


def main(argv: list[str] | None = None) -> int:
    config = tyro.cli(StudioConfig, args=argv, description=__doc__)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s", datefmt="%H:%M:%S")
    for noisy in ("websockets", "asyncio"):
        logging.getLogger(noisy).setLevel(logging.WARNING)
    try:
        app = StudioApp(config)
    except StudioError as e:
        print(f"anybody-studio: error: {e}", file=sys.stderr)
        return 2

    # Before the URLs are printed: whoever reads them may signal at once (a script, a test).
    stop_on_signals(app)
    if config.host not in LOCAL_HOSTS:
        print(f"anybody-studio: warning: serving on {config.host}, reachable from other machines", file=sys.stderr)
    print(f"AnyBody Studio running at {app.url}  (policy: {app.session.controller_label})", flush=True)
    if app.server.get_port() != config.port and config.port != 0:
        print(f"  (port {config.port} was taken)", flush=True)
    if app.api is not None:
        print(f"API at {app.api_url}/api  (OpenAPI docs: {app.api_url}/docs)", flush=True)
        if app.api.port != config.api_port and config.api_port != 0:
            print(f"  (API port {config.api_port} was taken)", flush=True)
    app.run()
    return 0


if __name__ == "__main__":
    sys.exit(main())
