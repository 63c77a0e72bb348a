"""Bad output paths and usage: one line and exit status 2 from every command, before any work."""

from __future__ import annotations

import pytest

from testbed import benchmark as benchmark_cli
from testbed import evaluate as evaluate_cli
from testbed import map as map_cli
from testbed import train as train_cli

from _support import one_line


def test_output_directory_that_is_a_file(write_scenario, flat_doc, tmp_path, capsys) -> None:
    path = write_scenario(flat_doc)
    taken = tmp_path / "taken"
    taken.write_text("x")
    one_line(capsys, map_cli.main([str(path), "--out", str(taken)]), "existing file")
    one_line(capsys, evaluate_cli.main(["--scenario", str(path), "--controller", "apf",
                                         "--out", str(taken / "sub")]), "cannot write")


def test_unwritable_output_fails_before_the_episodes(write_scenario, flat_doc, tmp_path,
                                                     capsys, monkeypatch) -> None:
    path = write_scenario(flat_doc)
    taken = tmp_path / "taken"
    taken.write_text("x")
    ran = []
    import testbed.results.evaluation

    monkeypatch.setattr(testbed.results.evaluation, "run_episodes",
                        lambda *a, **k: ran.append(1))
    one_line(capsys, evaluate_cli.main(["--scenario", str(path), "--controller", "apf",
                                         "--out", str(taken)]), "existing file")
    assert not ran


@pytest.mark.parametrize("main", [evaluate_cli.main, map_cli.main, benchmark_cli.main,
                                  train_cli.main])
def test_an_empty_output_path_is_refused(tmp_path, capsys, monkeypatch, main) -> None:
    """--out "" would write into the current directory."""
    monkeypatch.chdir(tmp_path)
    argv = ["--out", ""] if main is not map_cli.main else ["x.toml", "--out", ""]
    with pytest.raises(SystemExit) as exc:
        main(argv)
    one_line(capsys, exc.value.code, "--out", "not a path")
    assert not any(tmp_path.iterdir())


def test_missing_required_argument_isone_line(capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        map_cli.main([])
    one_line(capsys, exc.value.code, "required")
