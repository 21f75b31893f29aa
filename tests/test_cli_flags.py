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
