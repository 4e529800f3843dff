"""``anybody-studio`` as a user runs it: starts within seconds, prints its URL, serves, stops on Ctrl+C."""

import signal
import subprocess
import sys
import urllib.request

import pytest

from .e2e_helpers import printed_match

pytestmark = pytest.mark.e2e


def test_cli_prints_its_url_serves_the_page_and_stops_cleanly(tmp_path):
    proc = subprocess.Popen(
        [sys.executable, "-m", "anybody_studio.server.cli", "--port", "0", "--runs", str(tmp_path)],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        url = printed_match(proc, r"AnyBody Studio running at (http://127\.0\.0\.1:\d+)", "URL").group(1)
        with urllib.request.urlopen(url, timeout=30) as r:
            assert r.status == 200 and b"<html" in r.read(2000).lower()
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=120)  # a loaded machine can be slow to shut down
        assert proc.returncode == 0, out
        assert "Traceback" not in out
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
