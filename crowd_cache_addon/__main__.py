"""Command line: python -m crowd_cache_addon SUBCOMMAND ...

Each subcommand lives in crowd_cache_addon/cli/<name>.py with add_arguments(parser) and
run(args) -> exit status, and is imported only when chosen (simulate needs no bpy).
Errors of the project's own type print one line and exit 2; no traceback reaches the user.
SIGINT and SIGTERM print "interrupted" and exit 128 + the signal's number (130, 143), leaving no
partial file (core/files.py). Only results reach stdout: Blender's own log lines go to stderr.
"""

import os
import signal
import sys

if __name__ == "__main__":
    # Until core/files.py installs its handlers (a few imports away), an interrupt has nothing to
    # clean up: leave at once, with the same word and status.
    def _early_exit(signum, _frame):
        os.write(2, b"interrupted\n")
        os._exit(128 + signum)

    for _signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(_signum, _early_exit)

import argparse  # noqa: E402
import importlib  # noqa: E402

# Imported here, under the early exit above: an interrupt in an import statement inside main()
# would raise where nothing catches it.
from .cli import keep_stdout_for_results, results  # noqa: E402
from .core.errors import CrowdCacheError  # noqa: E402
from .core.files import install_signal_handlers, received_signal  # noqa: E402

SUBCOMMANDS = {
    "simulate": "Run the keyframe-cache planner on a JSON spec and print per-frame costs "
    "(no Blender).",
    "verify": "Compare reference skinning against Blender's own deformed mesh.",
    "export-texture": "Write a character's animation texture as OpenEXR plus a JSON layout.",
    "render": "Render a crowd headless to PNG frames and stats.json.",
    "bench": "Benchmarks side by side: cache vs skinning vs baked vs static, "
    "and Blender's own way.",
    "demo": "Render the built-in demo crowd and print a summary.",
}


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        sys.stderr.write(f"error: {message}\n")
        sys.exit(2)

    def print_help(self, file=None):  # asked for: a result, on stdout
        super().print_help(file or results())


def _run(argv) -> int:
    parser = _Parser(prog="python -m crowd_cache_addon", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name, help_text in SUBCOMMANDS.items():
        sub.add_parser(name, help=help_text, description=help_text)
    argv = sys.argv[1:] if argv is None else list(argv)
    # Parse the subcommand first, then let only that module add its options.
    known, _ = parser.parse_known_args(argv[:1] if argv and not argv[0].startswith("-") else argv)
    module = importlib.import_module(f".cli.{known.command.replace('-', '_')}", __package__)
    command_parser = _Parser(
        prog=f"python -m crowd_cache_addon {known.command}", description=SUBCOMMANDS[known.command]
    )
    module.add_arguments(command_parser)
    args = command_parser.parse_args(argv[1:])
    return int(module.run(args) or 0)


def main(argv=None, handle_signals: bool = False) -> int:
    """Run one command; `handle_signals` (the command line's own process): SIGINT and SIGTERM
    raise from the first line of the try on, so an interrupt anywhere is caught below, and are
    ignored once the work is done or refused (a signal during Python's and Blender's own shutdown
    would only turn the status into a crash, or print a traceback from an atexit callback)."""
    try:
        if handle_signals:
            install_signal_handlers()
        status = _run(argv)
        results().flush()  # a closed pipe shows here, not at exit
        return status
    except KeyboardInterrupt as error:  # Ctrl-C, or core.files.Interrupted for SIGTERM too
        sys.stderr.write("interrupted\n")
        return 128 + getattr(error, "signum", signal.SIGINT)
    except Exception as error:
        if received_signal() is not None:  # our Interrupted, turned into another exception
            sys.stderr.write("interrupted\n")
            return 128 + received_signal()
        if isinstance(error, CrowdCacheError):
            sys.stderr.write(f"error: {' '.join(str(error).splitlines())}\n")
            return 2
        if isinstance(error, BrokenPipeError):  # the reader of stdout went away (`| head`)
            _discard_stdout()
            return 128 + signal.SIGPIPE
        if os.environ.get("CROWD_CACHE_DEBUG"):  # a bug of ours: one line, the traceback on request
            raise
        text = " ".join(str(error).split())
        sys.stderr.write(
            f"internal error: {type(error).__name__}: {text} "
            "(set CROWD_CACHE_DEBUG=1 for the traceback)\n"
        )
        return 1
    finally:
        if handle_signals:
            for signum in (signal.SIGINT, signal.SIGTERM):
                signal.signal(signum, signal.SIG_IGN)


def _discard_stdout():
    with open(os.devnull, "w") as sink:
        os.dup2(sink.fileno(), results().fileno())


if __name__ == "__main__":
    keep_stdout_for_results()
    sys.exit(main(handle_signals=True))
