"""The README's examples cannot go stale: every quoted ``$ fwctl ...`` output is re-run and compared, and the
scenario file and controller it shows are the ones that command flies.

Comparison: README lines must appear in the command's output in order; a line ``  ...`` skips any number of
output lines. Text must match exactly (whitespace collapsed); numbers must match to their printed precision
(the README number is the output rounded to the README's digits, +-1 in the last digit), closed-loop figures
(``fwctl simulate``) within 2 % or 1 in the last digit, and controller timings (numbers followed by ``us``) are
not compared. Round-off figures (a README number in exponent notation below ``ROUND_OFF`` = 1e-9, such as a trim
residual of 3.76e-12) depend on the CPU (FMA, libm): the run's number must be below the same bound, not equal.

When a change alters a quoted output on purpose, re-run the commands and paste their real output with
``python tests/test_readme.py --update`` (the ``  ...`` elisions of a block are kept only where the block is
left unchanged; check the diff).
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from fwctl.cli import main

README = Path(__file__).parent.parent / "README.md"
_NUM = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
#: README numbers in exponent notation below this magnitude are round-off: compared as a bound, not a value.
ROUND_OFF = 1e-9


def _blocks() -> list[tuple[str, list[str]]]:
    """(command line, expected output lines) of every fenced block that starts with ``$ fwctl``."""
    text = README.read_text()
    out = []
    for m in re.finditer(r"```[a-z]*\n(.*?)```", text, flags=re.S):
        lines = m.group(1).rstrip("\n").split("\n")
        if lines[0].startswith("$ fwctl "):
            out.append((lines[0][2:], lines[1:]))
    return out


def _files() -> dict[str, str]:
    """The files the README shows: fenced blocks whose first line is ``# NAME.toml`` or ``# NAME.py``."""
    text = README.read_text()
    out = {}
    for m in re.finditer(r"```(?:toml|python)\n# (\S+\.(?:toml|py))\n(.*?)```", text, flags=re.S):
        out[m.group(1)] = m.group(2)
    return out


def _digits_unit(tok: str) -> float:
    mant = tok.lower().split("e")[0]
    exp = int(tok.lower().split("e")[1]) if "e" in tok.lower() else 0
    dec = len(mant.split(".")[1]) if "." in mant else 0
    return 10.0 ** (exp - dec)


def _match(expected: str, actual: str, closed_loop: bool) -> str | None:
    """None if ``actual`` matches ``expected`` under the rules of the module docstring, else the reason."""
    e_txt, a_txt = _NUM.split(expected), _NUM.split(actual)
    if [" ".join(t.split()) for t in e_txt] != [" ".join(t.split()) for t in a_txt]:
        return "text differs"
    e_num, a_num = _NUM.findall(expected), _NUM.findall(actual)
    for i, (e, a) in enumerate(zip(e_num, a_num, strict=True)):
        if e_txt[i + 1].startswith(" us"):
            continue
        ev, av = float(e), float(a)
        if "e" in e.lower() and abs(ev) < ROUND_OFF:
            if abs(av) >= ROUND_OFF:
                return f"round-off {e} (README) vs {a} (run), beyond {ROUND_OFF:g}"
            continue
        tol = _digits_unit(e) * 1.0001
        if closed_loop:
            tol = max(tol, 0.02 * abs(ev))
        if abs(ev - av) > tol:
            return f"number {e} (README) vs {a} (run)"
    return None


def _compare(expected: list[str], actual: list[str], closed_loop: bool) -> None:
    j = 0
    skipping = False
    for line in expected:
        if line.strip() == "...":
            skipping = True
            continue
        while True:
            assert j < len(actual), f"README line not found in the output: {line!r}\noutput:\n" + "\n".join(actual)
            why = _match(line, actual[j], closed_loop)
            j += 1
            if why is None:
                break
            assert skipping, f"README line {line!r}\n  vs output {actual[j - 1]!r}: {why}"
        skipping = False


BLOCKS = _blocks()


def test_the_readme_quotes_command_outputs():
    cmds = [c for c, _ in BLOCKS]
    assert len(cmds) >= 5 and any(c.startswith("fwctl simulate") for c in cmds)
    assert {"climb_and_turn.toml", "my_autopilot.py"} <= set(_files())
    assert len(_files()["my_autopilot.py"].splitlines()) <= 40  # the issue asks for ~30 lines


@pytest.mark.parametrize(("command", "expected"), BLOCKS, ids=[c[:60] for c, _ in BLOCKS])
def test_readme_output_matches_a_real_run(command, expected, tmp_path, monkeypatch, capsys):
    for name, body in _files().items():
        (tmp_path / name).write_text(body)
    monkeypatch.chdir(tmp_path)
    rc = main(shlex.split(command)[1:])
    out, err = capsys.readouterr()
    assert rc == 0, err
    closed_loop = command.startswith(("fwctl simulate", "fwctl mission"))
    _compare(expected, out.rstrip("\n").split("\n"), closed_loop=closed_loop)


def test_the_python_example_runs(tmp_path, monkeypatch):
    """The README's "From Python" block, with the scenario file and controller it names, as a user runs it."""
    text = README.read_text()
    code = next(m.group(1) for m in re.finditer(r"```python\n(.*?)```", text, flags=re.S)
                if m.group(1).startswith("from fwctl"))  # fmt: skip
    for name, body in _files().items():
        (tmp_path / name).write_text(body)
    monkeypatch.chdir(tmp_path)
    ns: dict = {}
    exec(compile(code, "README.md", "exec"), ns)  # noqa: S102 - the README's own example
    assert ns["res"].scenario.name == "climb-and-turn" and ns["res"].scenario.trim.Va == 22.0
    assert not ns["res"].trajectory.diverged


def test_the_checker_catches_a_stale_number():
    with pytest.raises(AssertionError, match="number 3.41"):
        _compare(["  altitude      3.41      8.29"], ["  altitude      3.52      8.29"], closed_loop=True)
    _compare(["  altitude      3.41      8.29"], ["  altitude      3.42      8.30"], closed_loop=False)
    with pytest.raises(AssertionError, match="number 0.641"):
        _compare(["zeta 0.641"], ["zeta 0.643"], closed_loop=False)
    _compare(["median 967.7 us"], ["median 12.0 us"], closed_loop=False)
    _compare(["residual 3.76e-12 (3 Newton iterations)"], ["residual 4.1e-12 (3 Newton iterations)"], False)
    with pytest.raises(AssertionError, match="round-off 3.76e-12"):
        _compare(["residual 3.76e-12 (3 Newton iterations)"], ["residual 2.0e-08 (3 Newton iterations)"], False)


def update_readme() -> int:
    """Re-run every quoted command whose output no longer matches and paste the real output; returns the count."""
    import contextlib
    import io
    import os
    import tempfile

    text = README.read_text()
    changed = 0
    with tempfile.TemporaryDirectory() as tmp:
        for name, body in _files().items():
            Path(tmp, name).write_text(body)
        cwd = os.getcwd()
        os.chdir(tmp)
        try:
            for command, expected in _blocks():
                buf = io.StringIO()
                with contextlib.redirect_stdout(buf):
                    assert main(shlex.split(command)[1:]) == 0, command
                actual = buf.getvalue().rstrip("\n").split("\n")
                try:
                    _compare(expected, actual, closed_loop=command.startswith("fwctl simulate"))
                except AssertionError:
                    old = "\n".join([f"$ {command}", *expected])
                    text = text.replace(old, "\n".join([f"$ {command}", *actual]), 1)
                    changed += 1
        finally:
            os.chdir(cwd)
    README.write_text(text)
    return changed


if __name__ == "__main__":
    import sys

    if sys.argv[1:] != ["--update"]:
        sys.exit("usage: python tests/test_readme.py --update")
    print(f"updated {update_readme()} README block(s)")
