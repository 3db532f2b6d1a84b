"""Measurements made in a fresh Python process (its peak memory and device count its own)."""

import json
import subprocess
import sys

TAG = "RESULT "


def run_child(code: str, args, *, what: str, env: dict | None = None) -> dict:
    """Run `code` with `args` in a new interpreter; it prints one line `RESULT {json}`,
    returned as a dict. RuntimeError naming `what`, with the end of its stderr, if not."""
    out = subprocess.run(
        [sys.executable, "-c", code, *map(str, args)], capture_output=True, text=True, env=env
    )
    line = [x for x in out.stdout.splitlines() if x.startswith(TAG)]
    if not line:
        raise RuntimeError(f"{what} failed: {out.stderr[-1500:]}")
    return json.loads(line[0][len(TAG) :])
