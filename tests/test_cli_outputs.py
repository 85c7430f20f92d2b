"""What each output of ``cncmotion convert`` guarantees (``cncmotion.fileio``; README "Output files"): one
commit point for the stream, its sidecar and the report, modes kept, symlinks followed, refusals before any
work, clean messages on a full disk, signals while writing or just after the rename."""

from __future__ import annotations

import errno
import os
import shutil
import signal
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from cncmotion import fileio
from cncmotion.cli import main

ROOT = Path(__file__).resolve().parents[1]
PROGRAM = "G21 G90 G94\nG0 X5 Y5\nG1 X20 F600\nG1 Y15 C45\nM2\n"
OLD = b"old contents\n"
HEADER = b"# cncmotion "


def cli(args, capsys):
    with pytest.raises(SystemExit) as exc:
        main([str(a) for a in args])
    out = capsys.readouterr()
    assert "Traceback" not in out.err
    assert out.err.count("\n") <= 2       # at most the summary line (and a warning) or one message line
    return exc.value.code, out.err


@pytest.fixture()
def part(tmp_path):
    path = tmp_path / "part.ngc"
    path.write_text(PROGRAM)
    return path


def convert(part, out, *more):
    return ["convert", part, "-m", "xyzac-trt", "-o", out, "-q", *more]


def leftovers(directory: Path) -> list[str]:
    return sorted(name for name in os.listdir(directory) if name.endswith(".part"))


@pytest.fixture()
def no_planning(monkeypatch):
    """Fail the test if the motion is planned: a refusal must come before any work."""
    import cncmotion.pipeline

    def planned(*args, **kwargs):
        raise AssertionError("the motion was planned before the refusal")
    monkeypatch.setattr(cncmotion.pipeline, "plan_motion", planned)


@pytest.mark.parametrize("mode", [0o444, 0o600, 0o640])
def test_a_replaced_target_keeps_its_mode(part, tmp_path, capsys, mode):
    out = tmp_path / "o.txt"
    out.write_bytes(OLD)
    out.chmod(mode)
    code, err = cli(convert(part, out), capsys)
    assert code == 0, err
    assert stat.S_IMODE(out.stat().st_mode) == mode
    assert out.read_bytes().startswith(HEADER)


def test_a_new_file_gets_the_umask_mode(part, tmp_path, capsys):
    previous = os.umask(0o027)
    try:
        code, err = cli(convert(part, tmp_path / "new.txt"), capsys)
    finally:
        os.umask(previous)
    assert code == 0, err
    assert stat.S_IMODE((tmp_path / "new.txt").stat().st_mode) == 0o640


def test_a_symlink_target_is_followed(part, tmp_path, capsys):
    real = tmp_path / "real.txt"
    real.write_bytes(OLD)
    link = tmp_path / "link.txt"
    link.symlink_to(real.name)
    dangling = tmp_path / "dangling.txt"
    dangling.symlink_to("made-by-the-link.txt")
    for target in (link, dangling):
        code, err = cli(convert(part, target), capsys)
        assert code == 0, err
        assert target.is_symlink()
    assert real.read_bytes().startswith(HEADER)
    assert (tmp_path / "made-by-the-link.txt").read_bytes().startswith(HEADER)


@pytest.mark.parametrize("case", ["program", "directory", "missing-directory", "report-missing-directory",
                                  "report-is-output", "report-is-sidecar", "program-via-symlink", "two-stdouts"])
def test_refusals_come_before_any_work(part, tmp_path, capsys, no_planning, case):
    out = tmp_path / "o.csv"
    args = {
        "program": convert(part, part),
        "directory": convert(part, tmp_path),
        "missing-directory": convert(part, tmp_path / "nowhere" / "o.csv"),
        "report-missing-directory": convert(part, out, "--report", tmp_path / "nowhere" / "r.json"),
        "report-is-output": convert(part, out, "--report", out),
        "report-is-sidecar": convert(part, out, "-f", "csv", "--report", str(out) + ".json"),
        "program-via-symlink": convert(part, tmp_path / "alias.ngc"),
        "two-stdouts": convert(part, "-", "--report", "-"),
    }[case]
    if case == "program-via-symlink":
        (tmp_path / "alias.ngc").symlink_to(part.name)
    code, err = cli(args, capsys)
    assert code == 4
    expected = {"program": "-o names the input", "directory": "is a directory", "missing-directory": "does not exist",
                "report-missing-directory": "does not exist", "report-is-output": "name the same file",
                "report-is-sidecar": "name the same file", "program-via-symlink": "-o names the input",
                "two-stdouts": "both write to standard output"}[case]
    assert err.startswith("cncmotion: error: ") and expected in err
    assert part.read_text() == PROGRAM
    assert not out.exists() and leftovers(tmp_path) == []


def test_stream_sidecar_and_report_commit_together(part, tmp_path, capsys, monkeypatch):
    """The report fails after the stream and its sidecar are complete: none of the three appears."""
    import cncmotion.commands.convert as convert_command

    def broken_report(*args, **kwargs):
        raise RuntimeError("report failed")
    monkeypatch.setattr(convert_command, "report_dict", broken_report)
    out = tmp_path / "o.csv"
    code, err = cli(convert(part, out, "-f", "csv", "--report", tmp_path / "r.json"), capsys)
    assert code == 70 and "internal error (RuntimeError: report failed)" in err
    assert sorted(os.listdir(tmp_path)) == ["part.ngc"]


def _full_disk_after(limit_bytes, monkeypatch):
    """Make every temporary's writes fail with ENOSPC once ``limit_bytes`` are written."""
    real_fdopen = fileio._fdopen

    class Full:
        def __init__(self, f):
            self._f, self._n = f, 0

        def write(self, data):
            self._n += len(data)
            if self._n > limit_bytes:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            return self._f.write(data)

        def __getattr__(self, name):
            return getattr(self._f, name)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return self._f.__exit__(*exc)

    monkeypatch.setattr(fileio, "_fdopen", lambda *args: Full(real_fdopen(*args)))


@pytest.mark.parametrize("fmt", ["halstreamer", "csv", "npz"])
def test_a_full_disk_is_a_clean_message_and_leaves_the_old_file(part, tmp_path, capsys, monkeypatch, fmt):
    out = tmp_path / "o.out"
    out.write_bytes(OLD)
    _full_disk_after(50_000, monkeypatch)
    code, err = cli(convert(part, out, "-f", fmt), capsys)
    assert code == 4
    assert err == f"cncmotion: error: {out}: cannot write: No space left on device; the file was not changed\n"
    assert out.read_bytes() == OLD and leftovers(tmp_path) == []


def test_a_full_tmpfs(part, tmp_path):
    """A real full file system: a 64 KiB tmpfs in a private mount namespace (root and unshare needed)."""
    if os.geteuid() != 0 or shutil.which("unshare") is None:
        pytest.skip("needs root and unshare to mount a small tmpfs")
    disk = tmp_path / "disk"
    disk.mkdir()
    script = (f"mount -t tmpfs -o size=64k tmpfs {disk} || exit 99; printf 'old contents\\n' > {disk}/o.txt; "
              f"{sys.executable} -m cncmotion convert {part} -m xyzac-trt -o {disk}/o.txt -q; echo \"rc=$?\"; "
              f"cat {disk}/o.txt; ls -a {disk}")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    run = subprocess.run(["unshare", "-m", "sh", "-c", script], capture_output=True, text=True, env=env)
    if run.returncode == 99 or "rc=" not in run.stdout:
        pytest.skip(f"cannot mount a tmpfs here: {run.stderr.strip()}")
    assert run.stderr == f"cncmotion: error: {disk}/o.txt: cannot write: No space left on device; the file was not changed\n"
    assert run.stdout.split() == ["rc=4", "old", "contents", ".", "..", "o.txt"]


def test_devices_are_written_directly(part, capsys):
    code, err = cli(convert(part, "/dev/null"), capsys)
    assert code == 0, err
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)
    if os.path.exists("/dev/full"):
        code, err = cli(convert(part, "/dev/full"), capsys)
        assert code == 4 and err == "cncmotion: error: /dev/full: cannot write: No space left on device\n"


def test_a_signal_while_writing_removes_the_temporaries(part, tmp_path, capsys, monkeypatch):
    """SIGTERM as the first chunk of the stream is written (what the CLI's handler does, called directly)."""
    from cncmotion.emit import halstreamer
    real_write = halstreamer.write

    def write_then_signal(f, values, meta, number_format, chunk_lines, progress=None):
        def progress_then_signal(done):
            fileio.on_signal(signal.SIGTERM)
        real_write(f, values, meta, number_format, 1000, progress_then_signal)
    monkeypatch.setattr(halstreamer, "write", write_then_signal)
    out = tmp_path / "o.txt"
    out.write_bytes(OLD)
    code, err = cli(convert(part, out), capsys)
    assert code == 143
    assert err == "cncmotion: error: interrupted by SIGTERM; no output file was written or changed\n"
    assert out.read_bytes() == OLD and leftovers(tmp_path) == []


def test_a_signal_as_a_temporary_is_made_is_delivered_after_it_is_registered(part, tmp_path, capsys, monkeypatch):
    real_mkstemp = fileio.tempfile.mkstemp

    def mkstemp_then_signal(*args, **kwargs):
        made = real_mkstemp(*args, **kwargs)
        fileio.on_signal(signal.SIGHUP)              # deferred: raised once the temporary is known
        return made
    monkeypatch.setattr(fileio.tempfile, "mkstemp", mkstemp_then_signal)
    code, err = cli(convert(part, tmp_path / "o.txt"), capsys)
    assert code == 129 and "interrupted by SIGHUP" in err
    assert leftovers(tmp_path) == [] and not (tmp_path / "o.txt").exists()


@pytest.mark.parametrize("when", ["between the renames", "after the commit"])
def test_a_signal_during_or_after_the_commit_does_not_claim_an_interruption(part, tmp_path, capsys, monkeypatch, when):
    import cncmotion.commands.convert as convert_command
    real_replace, real_commit = os.replace, convert_command.commit_outputs
    calls = []

    def replace_then_signal(src, dst):
        real_replace(src, dst)
        calls.append(dst)
        if when == "between the renames" and len(calls) == 1:
            fileio.on_signal(signal.SIGINT)

    def commit_then_signal():
        real_commit()
        if when == "after the commit":
            fileio.on_signal(signal.SIGINT)         # as the summary is printed
    monkeypatch.setattr(fileio.os, "replace", replace_then_signal)
    monkeypatch.setattr(convert_command, "commit_outputs", commit_then_signal)
    out = tmp_path / "o.csv"
    code, err = cli(convert(part, out, "-f", "csv", "--report", tmp_path / "r.json"), capsys)
    assert code == 0 and err == ""
    assert len(calls) == 3
    assert out.read_bytes().startswith(b"t,x,y,z,a,c\n") and (tmp_path / "r.json").exists()
    assert (tmp_path / "o.csv.json").exists() and leftovers(tmp_path) == []


def test_blocks_and_compare_refuse_their_input_as_output(part, tmp_path, capsys, no_planning):
    for args in (["blocks", part, "-o", part], ["compare", part, "-m", "xyzac-trt", "--json", part]):
        code, err = cli(args, capsys)
        assert code == 4 and "names the input" in err
    assert part.read_text() == PROGRAM
