"""``cncmotion convert A.ngc B.ngc ... -j N -o DIR``: several programs, each converted in a process of its own.

Every program is converted as ``convert PROGRAM -o DIR/STEM.EXT`` alone would (``convert.convert_program``:
its own output transaction, so each stream appears whole or not at all, whatever happens to the others), at
most N at a time, each in a fresh forked process (one process per program; with N > 1, on one thread each
unless ``CNCMOTION_WORKERS`` is set: ``cncmotion.parallel``).  Each program's messages (its
warnings, its summary line or its error line, which names the file) are printed together when it ends; the
exit status is the worst (largest) of the programs'.
"""

from __future__ import annotations

import contextlib
import io
import multiprocessing
import os
import sys
from multiprocessing.connection import wait

import click

from ..emit.formats import stream_format
from ..errors import EXIT_INTERNAL
from ..parallel import ENV_WORKERS


def batch_outputs(programs, directory: str, fmt: str) -> list[str]:
    """The stream file of each program: DIR/<stem><extension>; two programs of one stem are refused."""
    if not os.path.isdir(directory):
        raise click.UsageError(f"-o {directory}: with several programs (or -j), -o names an existing directory")
    extension = stream_format(fmt).extension
    outputs = []
    seen = {}
    for program in programs:
        stem = os.path.splitext(os.path.basename(program))[0]
        if stem in seen:
            raise click.UsageError(f"{program} and {seen[stem]} would both be written to {stem}{extension} in "
                                   f"{directory}; expected programs of different names")
        seen[stem] = program
        outputs.append(os.path.join(directory, stem + extension))
    return outputs


def convert_batch(job, programs, directory: str, jobs: int, report_path, convert_program) -> int:
    """Convert ``programs`` into ``directory`` in ``jobs`` processes, each by ``convert_program(job, program,
    output, label=program)`` (``convert.convert_program``); returns the worst exit status."""
    if report_path:
        raise click.UsageError("--report names one file: it is for a single program (without -j)")
    outputs = batch_outputs(programs, directory, job.fmt)
    context = multiprocessing.get_context("fork")
    results = {}
    running = {}                    # process sentinel -> (index, process, receiving end)
    worst = 0
    printed = 0
    pending = list(enumerate(zip(programs, outputs)))
    while pending or running:
        while pending and len(running) < jobs:
            i, (program, output) = pending.pop(0)
            receive, send = context.Pipe(duplex=False)
            process = context.Process(target=_child, args=(send, convert_program, job, program, output, jobs),
                                      daemon=True)
            process.start()
            send.close()
            running[process.sentinel] = (i, process, receive)
        for sentinel in wait(list(running)):
            i, process, receive = running.pop(sentinel)
            try:
                results[i] = receive.recv()
            except EOFError:             # the child died without a word (killed): an internal error
                results[i] = (EXIT_INTERNAL, f"cncmotion: error: {programs[i]}: the conversion process ended with "
                                             f"status {process.exitcode} before it reported\n")
            process.join()
            receive.close()
        while printed in results:         # each program's messages, in the order the programs were given
            code, messages = results.pop(printed)
            sys.stderr.write(messages)
            sys.stderr.flush()
            worst = max(worst, code)
            printed += 1
    return worst


def _child(send, convert_program, job, program: str, output: str, jobs: int = 1) -> None:
    if jobs > 1:            # the processes share the processors: one thread each unless CNCMOTION_WORKERS says
        os.environ.setdefault(ENV_WORKERS, "1")
    send.send(_convert_in_child(convert_program, job, program, output))
    send.close()


def _convert_in_child(convert_program, job, program: str, output: str) -> tuple[int, str]:
    """One program in the forked child: (exit status, its stderr text), as the CLI would give them."""
    from .. import cli, fileio

    messages = io.StringIO()
    with contextlib.redirect_stderr(messages):
        fileio.reset_signal_state()
        try:
            with fileio.output_transaction():
                convert_program(job, program, output, label=program)
            code = 0
        except BaseException as exc:        # noqa: BLE001: reported as the CLI reports it, in the parent's order
            code = cli.report(exc)
    return code, messages.getvalue()
