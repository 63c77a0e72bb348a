"""Every command's help: one line of description, one example, the defaults shown; one
``--scenario`` of several files in every command that takes scenarios."""

from __future__ import annotations

import argparse
import importlib

import pytest

from testbed import _cli

COMMANDS = ("benchmark", "evaluate", "generate", "map", "render", "report", "train")


class _Parsed(Exception):
    pass


def _parser(name: str, monkeypatch) -> argparse.ArgumentParser:
    """The parser a command builds (its main stops where it would parse)."""
    seen = {}

    def grab(self, args=None, namespace=None):  # noqa: ANN001, ANN202
        seen["parser"] = self
        raise _Parsed

    monkeypatch.setattr(_cli.ArgParser, "parse_args", grab)
    with pytest.raises(_Parsed):
        importlib.import_module(f"testbed.{name}").main([])
    return seen["parser"]


@pytest.mark.parametrize("name", COMMANDS)
def test_help_has_one_line_an_example_and_every_default(name: str, monkeypatch) -> None:
    p = _parser(name, monkeypatch)
    assert p.description and "\n" not in p.description and "``" not in p.description
    assert not p.description.startswith("CLI")
    assert p.epilog.startswith(f"example:\n  python -m testbed.{name} ")
    text = p.format_help()
    assert "(default: None)" not in text
    for action in p._actions:
        if not action.option_strings or isinstance(action, argparse._HelpAction):
            continue
        flag = action.option_strings[0]
        assert action.help, f"{name} {flag} has no help"
        d = action.default
        if action.required or d is None or d is False or d == [] or d == ():
            continue
        help_text = _cli.HelpFormatter(name)._get_help_string(action) % {"default": d}
        assert "default" in help_text, f"{name} {flag} hides its default {d!r}"
        if "default" not in action.help:  # the formatter's own: the value itself
            assert f"(default: {d})" in help_text


@pytest.mark.parametrize("name", [c for c in COMMANDS if c != "generate"])
def test_every_command_takes_several_scenarios_after_one_flag(name: str, monkeypatch,
                                                              tmp_path) -> None:
    p = _parser(name, monkeypatch)
    monkeypatch.undo()
    required = {"--out": str(tmp_path / "o.mp4")}
    args = p.parse_args(["--scenario", "a.toml", "test-1", "--scenario", "c.toml",
                         *[x for kv in required.items() for x in kv]])
    assert [str(s).rsplit("/", 1)[-1] for s in args.scenario] == ["a.toml", "test-1.toml",
                                                                  "c.toml"]


def test_one_name_per_concept(monkeypatch) -> None:
    """The same option name means the same thing in every command (older names stay as
    aliases)."""
    flags = {name: {f for a in _parser(name, monkeypatch)._actions for f in a.option_strings}
             for name in COMMANDS}
    assert {"--map-size", "--size-m"} <= flags["generate"] and "--map-size" in flags["train"]
    assert {"--chunk", "--chunk-size"} <= flags["train"] and "--chunk" in flags["benchmark"]
    assert {"--maps", "--count"} <= flags["generate"]
    assert {"--scenario", "--scenarios"} <= flags["train"]
    assert {"--max-time-s", "--max-seconds"} <= flags["render"]
    assert "--max-time-s" in flags["generate"]
    for name, names in flags.items():
        if "--controller" in names and name != "train":
            help_text = next(a.help for a in _parser(name, monkeypatch)._actions
                             if "--controller" in a.option_strings)
            assert "module.path:NAME" in help_text, name
