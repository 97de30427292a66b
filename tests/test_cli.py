"""The command line: every option of every command is explained in its --help."""

import argparse

import pytest

from robogp.diagrams.cli import build_parser


def _commands() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    return next(action for action in parser._actions if isinstance(action, argparse._SubParsersAction)).choices


@pytest.mark.parametrize("name", sorted(_commands()))
def test_every_option_has_a_help_text_and_a_folder_option_its_default(name, capsys):
    command = _commands()[name]
    for action in command._actions:
        assert action.help, f"robogp {name}: {action.option_strings or action.dest} has no help"
        if action.option_strings and action.metavar == "DIR":
            assert "default" in action.help, f"robogp {name} {action.option_strings[0]}: no default named"
    with pytest.raises(SystemExit):
        build_parser().parse_args([name, "--help"])
    usage = capsys.readouterr().out
    for action in command._actions:
        for option in action.option_strings:
            assert option in usage
