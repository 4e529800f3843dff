"""The shipped bundle set (anybody_studio/policy/default): what its manifest says is what is there."""

import hashlib
import json

import pytest

from anybody_studio.policy.bundle import load_bundle
from anybody_studio.server.bundle_catalog import default_bundle_dir

FOLDER = default_bundle_dir()
MANIFEST = json.loads((FOLDER / "manifest.json").read_text()) if (FOLDER / "manifest.json").is_file() else None
pytestmark = pytest.mark.skipif(MANIFEST is None, reason="no shipped bundle set")


def test_the_manifest_lists_every_shipped_bundle_once():
    listed = [b["file"] for b in MANIFEST["bundles"]]
    assert sorted(listed) == sorted(p.name for p in FOLDER.glob("*.pt"))
    assert "kp5.pt" in listed and len(set(listed)) == len(listed)


@pytest.mark.parametrize("entry", MANIFEST["bundles"] if MANIFEST else [], ids=lambda e: e["file"])
def test_each_entry_matches_its_file(entry):
    # A bundle copied in without re-shipping would leave the manifest (and docs/results.md) describing another.
    path = FOLDER / entry["file"]
    assert hashlib.sha256(path.read_bytes()).hexdigest() == entry["sha256"]
    assert path.stat().st_size == entry["bytes"]
    bundle = load_bundle(path)
    assert (bundle.stage, bundle.task, bundle.iteration) == (entry["stage"], entry["task"], entry["iteration"])
    assert not bundle.extra_state  # inference weights only
    assert bundle.metadata.get("corpus") is not None and entry["corpus"]
