"""The `treetamp` console command: import the CLI and run it, so that every ending is clean.

- Ctrl-C at any moment, the CLI's imports included: exit status 130 and one line. The
  handler also remembers the Ctrl-C, because some code turns the KeyboardInterrupt into
  another exception (numpy's C import reports it as "PyCapsule_Import could not import
  module datetime"): any exception after a Ctrl-C is the interrupt, not a crash.
- SIGTERM (`kill`, a batch scheduler's stop) ends the same way, exit status 143: the
  `finally` blocks run, so a bench stops its workers mid-trial and frees its folder (they
  kept running their trial when the parent died at once).
- A crash (a bug): exit status 3 and one line on stderr naming a log file that holds the
  traceback (`crash_report`; cli.main uses it for crashes inside a subcommand).

This module's own imports are the interpreter's built-in modules only (`_signal` is
loaded at start-up; `signal` would import enum first): nothing before the `try` below
can be caught, so nothing slow may run there.
"""
import sys

import _signal

INTERRUPTED = 130
TERMINATED = 143
CRASHED = 3
KEEP_LOGS = 50
_sigint_seen = False
_sigterm_seen = False


def _on_sigint(signum, frame):
    global _sigint_seen
    _sigint_seen = True
    raise KeyboardInterrupt


def _on_sigterm(signum, frame):
    global _sigint_seen, _sigterm_seen
    _sigint_seen = _sigterm_seen = True
    raise KeyboardInterrupt


def install_handlers() -> None:
    """Ctrl-C and SIGTERM as a KeyboardInterrupt that is remembered (see the module's doc)."""
    _signal.signal(_signal.SIGINT, _on_sigint)
    _signal.signal(_signal.SIGTERM, _on_sigterm)


def sigint_seen() -> bool:
    """Whether Ctrl-C was pressed since main() started (then an exception is its echo)."""
    return _sigint_seen


def main() -> int:
    try:
        install_handlers()
        from treetamp.cli import main as cli_main

        rc = cli_main()
    except KeyboardInterrupt:
        rc = interrupted()
    except Exception as exc:  # noqa: BLE001 - a crash outside cli.main (its import): same ending
        if _sigint_seen:
            rc = interrupted()
        else:
            print(crash_report(exc), file=sys.stderr)
            rc = CRASHED
    # Ctrl-C while the interpreter shuts down (threads joined, clients closed) ends the
    # process at once and silently, instead of a traceback from an atexit handler.
    _signal.signal(_signal.SIGINT, _signal.SIG_DFL)
    _signal.signal(_signal.SIGTERM, _signal.SIG_DFL)
    return rc


def interrupted() -> int:
    """The one line of a Ctrl-C (or SIGTERM); a second one from here on ends the process
    silently."""
    _signal.signal(_signal.SIGINT, _signal.SIG_DFL)
    _signal.signal(_signal.SIGTERM, _signal.SIG_DFL)
    if _sigterm_seen:
        print("treetamp: terminated", file=sys.stderr)
        return TERMINATED
    print("treetamp: interrupted", file=sys.stderr)
    return INTERRUPTED


def log_dirs() -> list:
    """Where crash logs go, first that works: $XDG_CACHE_HOME/treetamp/logs (default
    ~/.cache/treetamp/logs), else treetamp-logs in the temp directory."""
    import os
    import tempfile
    from pathlib import Path

    out = []
    try:
        out.append(Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "treetamp" / "logs")
    except (RuntimeError, KeyError):       # no home directory to be found
        pass
    out.append(Path(tempfile.gettempdir()) / "treetamp-logs")
    return out


def crash_report(exc: BaseException, argv: list[str] | None = None) -> str:
    """Write `exc`'s traceback and the command to a new log file; return the one line to
    print, which names that file (or says that no log could be written)."""
    import os
    import platform
    import shlex
    import time
    import traceback

    from treetamp import __version__

    argv = list(sys.argv if argv is None else argv)
    first = (str(exc).strip().splitlines() or [""])[0][:200]
    what = f"{type(exc).__name__}: {first}" if first else type(exc).__name__
    text = (f"treetamp {__version__} crashed at {time.strftime('%Y-%m-%d %H:%M:%S %z')}\n"
            f"command: {shlex.join(argv)}\ncwd: {os.getcwd()}\n"
            f"python {sys.version.split()[0]} on {platform.platform()}\n\n"
            + "".join(traceback.format_exception(exc)))
    stamp = f"{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}-{time.time_ns() % 10**6:06d}"
    for folder in log_dirs():
        try:
            folder.mkdir(parents=True, exist_ok=True)
            path = folder / f"crash-{stamp}.log"
            with open(path, "x", encoding="utf-8") as f:
                f.write(text)
        except OSError:
            continue
        _prune(folder)
        return f"treetamp: internal error ({what}); please report it with the log {path}"
    return f"treetamp: internal error ({what}); no log file could be written in {', '.join(map(str, log_dirs()))}"


def _prune(folder) -> None:
    """Keep the newest KEEP_LOGS crash logs."""
    import os

    try:
        logs = sorted((e.stat().st_mtime, e.path) for e in os.scandir(folder)
                      if e.name.startswith("crash-") and e.name.endswith(".log"))
    except OSError:
        return
    for _, path in logs[:max(0, len(logs) - KEEP_LOGS)]:
        try:
            os.unlink(path)
        except OSError:
            pass


if __name__ == "__main__":
    sys.exit(main())
