"""What every consumer check shares: how it fails, and how it reads its spec."""

import json
import sys


def fail(msg):
    """Prints ``FAIL: msg`` and exits 1 (the Rust test shows the output and fails)."""
    print(f"FAIL: {msg}", file=sys.stderr)
    sys.exit(1)


def spec_and_meta():
    """The JSON spec named by the first argument, and the metadata file its "meta" names."""
    spec = json.load(open(sys.argv[1]))
    return spec, json.load(open(spec["meta"]))
