"""Rerun every example of docs/WHICH_ACTIONS.md and write its real output under it.

    PYTHONPATH=src python scripts/which_actions_outputs.py

Each ```python block followed by a plain ``` block is run in a fresh interpreter; the plain block
becomes its stdout (escnn's ``[Memory] Loading ...`` cache lines removed). A failing example stops
the script with its stderr, and the page is left as it was. tests/eqcheck/test_which_actions_doc.py
reruns them and compares what is stable.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
DOC = ROOT / "docs" / "WHICH_ACTIONS.md"
PAIR = re.compile(r"(```python\n)(.*?)(```\n\n```\n)(.*?)(```)", re.S)


def main() -> int:
    from eqcheck.util.atomic import atomic_write_text

    text = DOC.read_text()
    outputs = []
    for m in PAIR.finditer(text):
        run = subprocess.run([sys.executable, "-c", m.group(2)], capture_output=True, text=True, timeout=1200)
        if run.returncode:
            print(run.stderr[-3000:], file=sys.stderr)
            raise SystemExit(f"an example of {DOC.name} failed (exit {run.returncode}); the page is unchanged")
        out = "\n".join(l for l in run.stdout.splitlines() if not l.startswith("[Memory]"))
        outputs.append(out + "\n")
        print(out, flush=True)
    it = iter(outputs)
    atomic_write_text(DOC, PAIR.sub(lambda m: m.group(1) + m.group(2) + m.group(3) + next(it) + m.group(5), text))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
