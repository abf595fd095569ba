"""Run many command lines of the real ``eqhand`` / ``eqcheck`` CLIs, each in its own process, fast.

``python cli_forkserver.py JOBS < cases.jsonl > results.jsonl``: imports torch and the CLIs once,
then forks one child per case (at most JOBS at a time). Each child is a fresh copy of this
pristine parent: it chdirs, sets the environment, runs ``main(argv)`` of the named CLI with
stdout/stderr going to files, and exits with its status (``sys.exit`` semantics, as the console
script). Cases: ``{"id", "cli": "eqhand" | "eqcheck", "argv": [...], "cwd", "env": {...}}``;
results: ``{"id", "rc", "stdout", "stderr", "seconds", "heavy_imports"}`` (escnn / jax / emlp / e3nn
if the probe imported them). The fork saves the ~1-5 s torch import
per case; the code run is the same as ``eqhand ARGS``.
"""

from __future__ import annotations

import json
import os
import sys
import time


def _child(case: dict, out_path: str, err_path: str) -> None:
    out_fd = os.open(out_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
    err_fd = os.open(err_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
    os.dup2(out_fd, 1)
    os.dup2(err_fd, 2)
    sys.stdout = os.fdopen(1, "w", buffering=1)
    sys.stderr = os.fdopen(2, "w", buffering=1)
    os.chdir(case.get("cwd") or ".")
    os.environ.update(case.get("env") or {})
    rc = 1
    try:
        if case.get("cli") == "eqcheck":
            from eqcheck.cli import main
        else:
            from eqhand.apps.cli import main
        sys.argv = [case.get("cli", "eqhand"), *case["argv"]]
        rc = main(case["argv"])
    except SystemExit as exc:  # argparse errors, --help
        rc = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except BaseException as exc:  # noqa: BLE001 - what a console script would do: traceback, status 1
        import traceback

        traceback.print_exc()
        rc = 1
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        with open(out_path + ".mods", "w") as fh:  # the heavy libraries this probe imported
            json.dump(sorted(m for m in ("escnn", "jax", "emlp", "e3nn") if m in sys.modules), fh)
        os._exit(int(rc or 0) & 0xFF)


def main() -> None:
    jobs = int(sys.argv[1]) if len(sys.argv) > 1 else 2
    import tempfile

    import torch  # noqa: F401 - the expensive import shared by all children

    import eqcheck.cli  # noqa: F401
    import eqcheck.report  # noqa: F401
    import eqhand.checkpoint  # noqa: F401
    import eqhand.apps.cli  # noqa: F401
    import eqhand.data.storage  # noqa: F401
    import eqhand.data.verification  # noqa: F401
    import eqhand.apps.predict  # noqa: F401
    import eqhand.registry  # noqa: F401
    import eqhand.train  # noqa: F401 - none of these imports escnn or jax (the probes build no model)

    torch.set_num_threads(1)
    cases = [json.loads(line) for line in sys.stdin if line.strip()]
    tmp = tempfile.mkdtemp(prefix="eqhand-probes-")
    running: dict[int, tuple[dict, float, str, str]] = {}
    pending = list(cases)
    while pending or running:
        while pending and len(running) < jobs:
            case = pending.pop(0)
            out_path, err_path = os.path.join(tmp, f"{case['id']}.out"), os.path.join(tmp, f"{case['id']}.err")
            t0 = time.perf_counter()
            pid = os.fork()
            if pid == 0:
                _child(case, out_path, err_path)
            running[pid] = (case, t0, out_path, err_path)
        pid, status = os.wait()
        case, t0, out_path, err_path = running.pop(pid)
        with open(out_path, errors="replace") as fo, open(err_path, errors="replace") as fe:
            res = {"id": case["id"], "rc": os.waitstatus_to_exitcode(status), "stdout": fo.read(),
                   "stderr": fe.read(), "seconds": round(time.perf_counter() - t0, 3)}
        with open(out_path + ".mods") as fm:
            res["heavy_imports"] = json.load(fm)
        print(json.dumps(res), flush=True)


if __name__ == "__main__":
    main()
