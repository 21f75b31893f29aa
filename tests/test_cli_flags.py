"""The flags every ``fwctl`` command shares (one parent parser) and the error contract of the entry point:
one line and exit 2 by default, the full traceback with ``--traceback``, a quiet exit 0 on a closed pipe and one
line with exit 130 on an interrupt."""

from __future__ import annotations

import argparse
import sys

import pytest

from fwctl.cli import app
from fwctl.cli.app import COMMANDS, build_parser, main


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def test_every_command_takes_json_and_traceback_from_the_shared_parent():
    subs = _subparsers(build_parser())
    assert set(subs) == set(COMMANDS)
    for name, p in subs.items():
        flags = {s for a in p._actions for s in a.option_strings}
        assert {"--json", "--traceback"} <= flags, name
        json_actions = [a for a in p._actions if "--json" in a.option_strings]
        assert len(json_actions) == 1, name


def test_condition_flags_are_the_same_on_every_closed_loop_command():
    subs = _subparsers(build_parser())
    for name in ("simulate", "compare", "montecarlo"):
        va = next(a for a in subs[name]._actions if "--va" in a.option_strings)
        assert va.default is None and not va.required, name
    for name in ("trim", "linearize", "modes"):
        va = next(a for a in subs[name]._actions if "--va" in a.option_strings)
        assert va.required, name


@pytest.mark.parametrize("where", ["before", "after"])
def test_traceback_flag_shows_the_traceback(where, capsys):
    argv = ["trim", "--aircraft", "no-such-aircraft", "--va", "25"]
    argv = ["--traceback", *argv] if where == "before" else [*argv, "--traceback"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "no such aircraft file" in err and "Traceback (most recent call last)" in err


def test_without_traceback_an_error_is_one_line(capsys):
    assert main(["trim", "--aircraft", "no-such-aircraft", "--va", "25"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_an_interrupt_is_one_line_and_exit_130(monkeypatch, capsys):
    def interrupted(args):
        raise KeyboardInterrupt

    cmd = COMMANDS["trim"]
    monkeypatch.setitem(app.COMMANDS, "trim", type(cmd)(cmd.add, interrupted, cmd.table))
    assert main(["trim", "--aircraft", "aerosonde", "--va", "25"]) == 130
    err = capsys.readouterr().err
    assert err.strip() == "fwctl: interrupted"


class _ClosedPipe:
    """A stdout whose reader has gone (``fwctl trim ... | head -1`` after the first line)."""

    def write(self, text: str) -> int:
        raise BrokenPipeError(32, "Broken pipe")

    def flush(self) -> None:
        raise BrokenPipeError(32, "Broken pipe")


def test_a_closed_pipe_ends_quietly_with_exit_0(monkeypatch, capsys):
    monkeypatch.setattr(sys, "stdout", _ClosedPipe())
    assert main(["trim", "--aircraft", "aerosonde", "--va", "25"]) == 0
    monkeypatch.undo()
    assert capsys.readouterr().err == ""


def test_ctrl_c_on_a_montecarlo_is_one_line_and_keeps_its_runs(tmp_path):
    """A real Ctrl-C (SIGINT to the process group, as a terminal sends it) during a campaign on the local Dask
    cluster: exit 130, the one line on stderr (no worker tracebacks, no Dask shutdown warnings), and the runs
    recorded so far kept in results.jsonl (so that the same command resumes)."""
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "mc"
    cmd = [sys.executable, "-m", "fwctl", "montecarlo", "--aircraft", "aerosonde", "--controllers", "pid",
           "--scenario", "altitude-step", "--runs", "200", "--out", str(out), "--no-progress"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))  # fmt: skip
    results = out / "results.jsonl"
    t0 = time.monotonic()
    while not (results.is_file() and results.read_text().count("\n") >= 2) and time.monotonic() - t0 < 240:
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.5)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert err.strip().splitlines() == ["fwctl: interrupted"], err
    assert 2 <= results.read_text().count("\n") < 200
