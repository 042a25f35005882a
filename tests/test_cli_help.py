"""Every verb and option explains itself in --help."""
from __future__ import annotations

import argparse

import pytest

from sbaes.cli import ORDER, build_parser, main


def _subparsers():
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return parser, action


def test_every_option_of_every_verb_has_help():
    _, sub = _subparsers()
    missing = [f"{name} {'/'.join(a.option_strings) or a.dest}"
               for name, p in sub.choices.items() for a in p._actions
               if not isinstance(a, argparse._HelpAction) and not (a.help or "").strip()]
    assert missing == []


def test_top_level_help_lists_every_verb_and_run_names_plot(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    for name in ORDER:
        assert f"    {name} " in out
    run_line = next(line for line in out.splitlines() if line.strip().startswith("run "))
    assert "plot" in run_line


def test_predict_without_region_hints_only_at_options_it_has(tmp_path, capsys):
    assert main(["predict", "die_on_table", "--release", "x=0,y=0,z=0.8",
                 "--run", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "sbaes run die_on_table --samples" in out and "--learn" not in out
