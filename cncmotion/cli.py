"""Command line: ``cncmotion COMMAND ...``.  Only this module prints errors and chooses exit codes.

Every failure ends in one message line on stderr and an exit status of the table in ``cncmotion.errors``
(and the README's "Exit codes"); no traceback reaches a user unless ``cncmotion --debug COMMAND ...`` asks for
it.  Every command runs inside one ``fileio.output_transaction``: the files it writes are renamed into place
together when it succeeds and removed when it fails or a SIGINT, SIGTERM or SIGHUP stops it.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import signal
import sys
import traceback

import click

from . import __version__, fileio
from .errors import (EXIT_INTERNAL, EXIT_IO, EXIT_USAGE, CncMotionError, Interrupted, PipeClosed, one_line)

# command name -> (module, attribute, one-line help).  Commands are imported only when run, so that
# ``cncmotion --help`` and a single command stay fast.
COMMANDS = {
    "blocks": ("cncmotion.commands.blocks", "blocks", "Parse a part program and list its blocks (CSV or JSON)."),
    "convert": ("cncmotion.commands.convert", "convert", "Convert a part program into a dense joint-reference stream."),
    "machines": ("cncmotion.commands.machines", "machines", "List the shipped machines, or check a machine YAML."),
    "compare": ("cncmotion.commands.compare", "compare", "Compare linear, biarc and subdivision joint trajectories."),
    "check": ("cncmotion.commands.check", "check", "Check any joint stream against a machine's limits."),
    "sweep": ("cncmotion.commands.sweep", "sweep", "Swept surface of a cylindrical cutter under the subdivided motion."),
    "warmup": ("cncmotion.commands.warmup", "warmup", "Compile and cache the kernels a conversion uses (once, after installing)."),
    "fourbar": ("cncmotion.commands.fourbar", "fourbar", "Planar four-bar coupler motion by constrained subdivision."),
}

HANDLED_SIGNALS = tuple(s for s in (signal.SIGINT, signal.SIGTERM, getattr(signal, "SIGHUP", None)) if s is not None)
MAX_INTERNAL_TEXT = 200          # characters of an internal exception's text in its message line

# glibc malloc for a conversion's large temporaries (``tune_malloc``): blocks up to MMAP_THRESHOLD come from the
# heap, which keeps up to TRIM_THRESHOLD of freed memory and grows by TOP_PAD beyond a request
MALLOC_MMAP_THRESHOLD = 32 * 2 ** 20       # glibc's largest (its dynamic threshold's ceiling)
MALLOC_TRIM_THRESHOLD = 2 ** 30
MALLOC_TOP_PAD = 64 * 2 ** 20
MALLOC_ARENA_MAX = 1                        # the worker threads (``cncmotion.parallel``) allocate from the one heap

_debug = False
_NO_ARGS_IS_HELP = getattr(click.exceptions, "NoArgsIsHelpError", ())


class LazyGroup(click.Group):
    def list_commands(self, ctx):
        return sorted(COMMANDS)

    def get_command(self, ctx, name):
        if name not in COMMANDS:
            return None
        module_name, attr, _ = COMMANDS[name]
        return getattr(importlib.import_module(module_name), attr)

    def format_commands(self, ctx, formatter):
        rows = [(name, COMMANDS[name][2]) for name in self.list_commands(ctx)]
        with formatter.section("Commands"):
            formatter.write_dl(rows)

    def invoke(self, ctx):
        """Run the command inside one output transaction; a closed stdout becomes PipeClosed (click itself
        would turn it into a silent exit 1)."""
        fileio.reset_signal_state()
        try:
            with fileio.output_transaction():
                return super().invoke(ctx)
        except BrokenPipeError:
            raise PipeClosed() from None


def _set_debug(ctx, param, value):
    global _debug
    _debug = bool(value)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="cncmotion")
@click.option("--debug", is_flag=True, is_eager=True, expose_value=False, callback=_set_debug,
              help="On an error, print the Python traceback before the message.")
def cli():
    """cncmotion: 5-axis NC programs to dense joint-reference streams, with C1 quaternion motion."""


def tune_malloc() -> bool:
    """Keep freed memory in glibc's heap for reuse (``MALLOC_*`` above) instead of returning it to the system.

    A conversion allocates and frees arrays of a few to a few hundred MB many times over (the time law's grid
    and quadrature nodes, the samples, the text); with glibc's defaults each one above its dynamic mmap
    threshold is a fresh mapping whose every page is faulted in and zeroed by the kernel (the impeller: 330 k
    page faults, 1.2 s of system time; with these settings 115 k and 0.85 s, the peak resident memory the
    same).  One arena: a worker thread's freed arrays are reused by the others instead of kept in an arena of
its own (two threads raised the impeller's peak by a third).  Only where glibc's ``mallopt`` exists, and not when the user tunes malloc already (``GLIBC_TUNABLES``
    or a ``MALLOC_*`` variable); nothing computed changes.  Returns whether the settings were made."""
    if not sys.platform.startswith("linux") or "GLIBC_TUNABLES" in os.environ or any(
            k.startswith("MALLOC_") for k in os.environ):
        return False
    try:
        import ctypes
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    # M_MMAP_THRESHOLD (-3), M_TRIM_THRESHOLD (-1), M_TOP_PAD (-2), M_ARENA_MAX (-8): each returns 1 on success
    return all([mallopt(-3, MALLOC_MMAP_THRESHOLD), mallopt(-1, MALLOC_TRIM_THRESHOLD), mallopt(-2, MALLOC_TOP_PAD),
                mallopt(-8, MALLOC_ARENA_MAX)])


def main(argv=None):
    """Console entry point: runs the CLI, turns every failure into one message line and its exit status.

    SIGINT, SIGTERM and SIGHUP are handled as ``fileio.on_signal`` says (temporaries removed, exit 128 + N);
    once the command has ended, later signals are ignored (from the console: SIG_IGN until the process exits),
    so that the exit status and message stay those of what happened.  Called with ``argv`` (tests,
    embedding), the previous handlers are restored on return; from the console (no ``argv``) the process's
    malloc is tuned first (``tune_malloc``).
    """
    global _debug
    _debug = False
    if argv is None:
        tune_malloc()
    previous = {s: signal.signal(s, _on_signal) for s in HANDLED_SIGNALS}
    previous[signal.SIGALRM] = signal.signal(signal.SIGALRM, _on_retry)
    try:
        code = run(argv)
    except Interrupted as exc:               # a signal inside the reporting of another failure
        code = exc.exit_code
    finally:
        fileio.ignore_signals()
        if argv is not None:
            for s, handler in previous.items():
                signal.signal(s, handler)
        else:
            # the interpreter's shutdown puts the default handlers back (not SIG_IGN): a signal then would kill
            # the process, and its status would claim an interruption of a finished command
            for s in HANDLED_SIGNALS + (signal.SIGALRM,):
                signal.signal(s, signal.SIG_IGN)
    sys.exit(code)


def run(argv=None) -> int:
    """The CLI's exit status for ``argv``; prints the message of a failure (see the module docstring)."""
    try:
        code = cli.main(args=argv, prog_name="cncmotion", standalone_mode=False)
        sys.stdout.flush()
    except BaseException as exc:             # noqa: BLE001: every failure gets its one line, none a traceback
        fileio.ignore_signals()
        return report(exc)
    fileio.ignore_signals()
    return code if isinstance(code, int) else 0


def report(exc: BaseException) -> int:
    """Print the one message line of ``exc`` (after its traceback with --debug) and return its exit status."""
    exc = _signal_inside(exc) or exc
    if _debug and not isinstance(exc, (PipeClosed, BrokenPipeError, SystemExit)):
        with contextlib.suppress(OSError, ValueError):
            traceback.print_exception(exc)
    if isinstance(exc, (PipeClosed, BrokenPipeError)):    # BrokenPipeError: the final flush, or --help | head
        _silence_stdout()
        return PipeClosed.exit_code
    if isinstance(exc, SystemExit):
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    if isinstance(exc, Interrupted):
        return _fail(f"cncmotion: error: interrupted by {exc}; no output file was written or changed",
                     exc.exit_code)
    if isinstance(exc, (click.exceptions.Abort, KeyboardInterrupt)):    # Ctrl-C before the handlers were set
        return _fail("cncmotion: error: interrupted; no output file was written or changed", 128 + signal.SIGINT)
    if isinstance(exc, _NO_ARGS_IS_HELP):                 # `cncmotion` alone: the help, as click prints it
        with contextlib.suppress(OSError, ValueError):
            exc.show()
        return EXIT_USAGE
    if isinstance(exc, click.UsageError):
        where = f" (see '{exc.ctx.command_path} --help')" if exc.ctx is not None else ""
        return _fail(f"cncmotion: error: {one_line(exc.format_message())}{where}", EXIT_USAGE)
    if isinstance(exc, click.ClickException):
        return _fail(f"cncmotion: error: {one_line(exc.format_message())}", exc.exit_code)
    if isinstance(exc, CncMotionError):
        return _fail(exc.user_message(), exc.exit_code)
    if isinstance(exc, OSError):
        name = f"{exc.filename}: " if exc.filename else ""
        return _fail(f"cncmotion: error: {name}{exc.strerror or exc}", EXIT_IO)
    if isinstance(exc, MemoryError):
        return _fail("cncmotion: error: internal error: out of memory (a resource bound was not checked before "
                     "the work started); rerun with --debug to see where, and please report it", EXIT_INTERNAL)
    text = one_line(str(exc))
    if len(text) > MAX_INTERNAL_TEXT:
        text = text[:MAX_INTERNAL_TEXT] + "..."
    return _fail(f"cncmotion: error: internal error ({type(exc).__name__}: {text}); rerun with --debug to "
                 "see the traceback, and please report it", EXIT_INTERNAL)


def _signal_inside(exc: BaseException) -> BaseException | None:
    """The Interrupted or PipeClosed that ``exc`` wraps, if any: a signal handled while a compiled kernel runs
    comes back as "SystemError: ... returned a result with an exception set", caused by the Interrupted."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, (Interrupted, PipeClosed)):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


def _fail(message: str, code: int) -> int:
    with contextlib.suppress(OSError, ValueError):
        sys.stderr.write(message + "\n")
        sys.stderr.flush()
    return code


# A Python function that a compiled library calls back from C (llvmlite's object cache, while numba compiles a
# kernel) cannot pass an exception on: Python prints it as "Exception ignored ... Traceback" and the command
# goes on.  A signal that arrives in such a frame is tried again a few milliseconds later (SIGALRM), until it
# arrives outside one.
FOREIGN_CALLBACK_PACKAGES = (os.sep + "llvmlite" + os.sep,)
SIGNAL_RETRY_S = 0.005
_retry_signum: int | None = None


def _in_foreign_callback(frame) -> bool:
    while frame is not None:
        if any(part in frame.f_code.co_filename for part in FOREIGN_CALLBACK_PACKAGES):
            return True
        frame = frame.f_back
    return False


def _on_signal(signum, frame):
    global _retry_signum
    if _in_foreign_callback(frame):
        _retry_signum = signum
        signal.setitimer(signal.ITIMER_REAL, SIGNAL_RETRY_S)
        return
    _retry_signum = None
    fileio.on_signal(signum)


def _on_retry(signum, frame):
    if _retry_signum is not None:
        _on_signal(_retry_signum, frame)


def _silence_stdout() -> None:
    """Point stdout at /dev/null, so that the interpreter's last flush of a closed pipe prints nothing."""
    with contextlib.suppress(OSError, ValueError, AttributeError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)


if __name__ == "__main__":
    main()
