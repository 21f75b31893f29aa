"""Output folders are never mixed nor half-written (issue 23): a report is staged beside its target and replaces
it whole; a failure or an interrupt leaves the target as it was; a foreign folder is refused before any run."""

from __future__ import annotations

import pytest

from fwctl.cli import main
from fwctl.reports.outdir import MARKER, OutputFolderError, staged_output


def _leftovers(parent):
    return sorted(p.name for p in parent.iterdir() if ".partial-" in p.name or ".old-" in p.name)


def test_a_previous_report_is_replaced_whole(tmp_path):
    out = tmp_path / "rep"
    with staged_output(out) as tmp:
        (tmp / "report.md").write_text("first")
        (tmp / "runs").mkdir()
        (tmp / "runs" / "old_run.npz").write_bytes(b"x")
    assert (out / MARKER).is_file() and (out / "runs" / "old_run.npz").is_file()
    with staged_output(out) as tmp:
        assert tmp != out and (out / "report.md").read_text() == "first"  # the old report stays until the end
        (tmp / "report.md").write_text("second")
    assert (out / "report.md").read_text() == "second"
    assert not (out / "runs").exists()  # nothing of the older report is left beside the new one
    assert _leftovers(tmp_path) == []


@pytest.mark.parametrize("exc", [RuntimeError("a run failed"), KeyboardInterrupt()])
def test_a_failure_leaves_the_target_as_it_was(tmp_path, exc):
    out = tmp_path / "rep"
    with staged_output(out) as tmp:
        (tmp / "report.md").write_text("good")
    with pytest.raises(type(exc)), staged_output(out) as tmp:
        (tmp / "results.json").write_text("{half")
        raise exc
    assert (out / "report.md").read_text() == "good" and not (out / "results.json").exists()
    assert _leftovers(tmp_path) == []


def test_a_foreign_folder_is_refused(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("do not delete")
    with pytest.raises(OutputFolderError, match="not empty and holds no fwctl report"), staged_output(out):
        pass
    assert (out / "thesis.tex").read_text() == "do not delete"
    (tmp_path / "afile").write_text("")
    with pytest.raises(OutputFolderError, match="is a file"), staged_output(tmp_path / "afile"):
        pass


def test_an_old_report_without_the_marker_counts_as_a_report(tmp_path):
    out = tmp_path / "rep"
    out.mkdir()
    (out / "report.md").write_text("old")
    (out / "results.json").write_text("[]")
    with staged_output(out) as tmp:
        (tmp / "report.md").write_text("new")
    assert (out / "report.md").read_text() == "new" and not (out / "results.json").exists()


def test_compare_refuses_a_foreign_folder_before_flying(tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep")
    argv = ["compare", "--aircraft", "aerosonde", "--controllers", "pid", "--scenarios", "altitude-step",
            "--estimators", "truth", "--turbulence", "none", "--no-gym", "--robustness-runs", "0", "--workers", "0",
            "--out", str(out)]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "not empty and holds no fwctl report" in err and len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]
