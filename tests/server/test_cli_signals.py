"""Ctrl+C stops the studio wherever it lands, even inside the main loop's own wait (a deadlock once in CI)."""

import subprocess
import sys
import textwrap

# The loop waits with ``stop.wait(pause)``, holding that event's lock for a few bytecodes each pass. A signal
# handler that set the event there would wait for the lock its own thread holds, for ever. The script makes
# the signal land in exactly that window; the studio must still stop.
SCRIPT = textwrap.dedent(
    """
    import os, signal, sys
    from anybody_studio.server.app import StudioApp, StudioConfig
    from anybody_studio.server.cli import stop_on_signals

    app = StudioApp(StudioConfig(port=0, api=False, runs=(sys.argv[1],), auto_reset=False))
    stop_on_signals(app)
    with app._stop._cond:  # what the loop's thread holds inside stop.wait()
        os.kill(os.getpid(), signal.SIGINT)
        for _ in range(10_000):  # the handler runs here, at a bytecode boundary
            pass
    app.run()
    print("stopped cleanly")
    """
)


def test_ctrl_c_inside_the_loops_wait_still_stops_the_studio(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(tmp_path)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=180,  # a deadlock fails here instead of hanging the suite
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "stopped cleanly" in proc.stdout
