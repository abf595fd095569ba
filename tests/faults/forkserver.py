"""A server that runs ``eqhand`` / ``eqcheck`` command lines in forked children, for the fault suite.

``python forkserver.py`` imports torch and the CLIs once, then answers one JSON request per line
on stdin with one JSON line on stdout:

* ``{"op": "start", "id", "cli", "argv", "cwd", "env"}`` forks a child that runs ``main(argv)`` of
  the named CLI exactly as the console script would (stdout / stderr to files) and answers
  ``{"id", "pid"}`` at once; the caller may ``kill -9`` that pid whenever it likes;
* ``{"op": "wait", "id"}`` waits for the child: ``{"id", "rc", "signal", "stdout", "stderr", "seconds"}``
  (``rc`` is ``-9`` for a child killed by SIGKILL).

Each child is a fresh copy of the pristine parent (no state from earlier cases); the fork saves the
seconds of importing torch per case, and the code run is the code ``eqhand ARGS`` runs.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import tempfile
import time


def _child(case: dict, out_path: str, err_path: str) -> None:
    signal.signal(signal.SIGINT, signal.default_int_handler)
    out_fd = os.open(out_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
    err_fd = os.open(err_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
    os.dup2(out_fd, 1)
    os.dup2(err_fd, 2)
    os.close(out_fd)
    os.close(err_fd)
    encoding = (case.get("env") or {}).get("PYTHONIOENCODING", "utf-8")
    sys.stdout = open(1, "w", buffering=1, encoding=encoding, closefd=False)
    sys.stderr = open(2, "w", buffering=1, encoding=encoding, errors="backslashreplace", closefd=False)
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
    except BaseException:  # noqa: BLE001 - what a console script does: a traceback and status 1
        import traceback

        traceback.print_exc()
        rc = 1
    finally:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        finally:
            os._exit(int(rc or 0) & 0xFF)


def _warm_up(tmp: str) -> None:
    """Pay once, in the parent, for what every child would import or compute the same way: torch's
    deterministic mode (it imports the compiler stack), matplotlib and its fonts, trimesh, the
    report's templates, the mesh template and its joint regressor (pure, cached functions)."""
    import torch

    torch.use_deterministic_algorithms(True)
    torch.use_deterministic_algorithms(False)
    import eqcheck.report  # noqa: F401
    import trimesh  # noqa: F401

    from eqhand.hand.joints import default_regressor
    from eqhand.run_log import plot_curves

    default_regressor(954)
    plot_curves([{"epoch": 1, "loss": 1.0, "vertex": 1.0, "laplacian": 1.0, "val": {"mpvpe": 1.0, "pa_mpvpe": 1.0}}],
                os.path.join(tmp, "warm.png"), title="warm")


def main() -> None:
    import torch

    import eqcheck.cli  # noqa: F401
    import eqhand.apps.cli  # noqa: F401
    import eqhand.apps.compare  # noqa: F401
    import eqhand.apps.predict  # noqa: F401
    import eqhand.data.storage  # noqa: F401
    import eqhand.train  # noqa: F401
    from eqhand.registry import build_model

    torch.set_num_threads(1)
    build_model  # noqa: B018 - the registry is imported; the baselines build without escnn or jax
    tmp = tempfile.mkdtemp(prefix="eqhand-faults-")
    _warm_up(tmp)
    running: dict[str, tuple[int, float, str, str]] = {}
    reply = os.fdopen(os.dup(1), "w", buffering=1)
    print(json.dumps({"ready": True}), file=reply)
    for line in sys.stdin:
        if not line.strip():
            continue
        req = json.loads(line)
        if req["op"] == "start":
            out_path, err_path = os.path.join(tmp, f"{req['id']}.out"), os.path.join(tmp, f"{req['id']}.err")
            t0 = time.perf_counter()
            pid = os.fork()
            if pid == 0:
                _child(req, out_path, err_path)
            running[req["id"]] = (pid, t0, out_path, err_path)
            print(json.dumps({"id": req["id"], "pid": pid}), file=reply)
        elif req["op"] == "wait":
            pid, t0, out_path, err_path = running.pop(req["id"])
            _, status = os.waitpid(pid, 0)
            sig = os.WTERMSIG(status) if os.WIFSIGNALED(status) else 0
            rc = -sig if sig else os.WEXITSTATUS(status)
            with open(out_path, errors="replace") as o, open(err_path, errors="replace") as e:
                answer = {"id": req["id"], "rc": rc, "signal": sig, "stdout": o.read(), "stderr": e.read(),
                          "seconds": time.perf_counter() - t0}
            print(json.dumps(answer), file=reply)


if __name__ == "__main__":
    main()
