"""Ctrl+C stops the studio wherever it lands in the main loop (it once deadlocked there, in CI)."""

import subprocess
import sys
import textwrap

# Python runs a signal handler on the main thread, which is the loop's: the handler must take no lock that
# the loop may hold (an ``Event.set`` there once waited for the lock of the event the loop was waiting on).
SCRIPT = textwrap.dedent(
    """
    import os, signal, sys, threading
    from anybody_studio.server.app import StudioApp, StudioConfig
    from anybody_studio.server.cli import stop_on_signals

    app = StudioApp(StudioConfig(port=0, api=False, runs=(sys.argv[1],), auto_reset=False))
    stop_on_signals(app)
    threading.Timer(1.0, os.kill, (os.getpid(), signal.SIGINT)).start()  # lands mid-loop
    app.run()
    print("stopped cleanly")
    """
)


def test_ctrl_c_in_the_running_loop_stops_the_studio(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(tmp_path)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=180,  # a deadlock fails here instead of hanging the suite
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "stopped cleanly" in proc.stdout
