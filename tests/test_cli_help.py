"""Every command's --help ends with an example that names the command itself."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from navrl.cli import cli

COMMANDS = sorted(cli.commands)


def test_the_group_help_lists_every_command():
    out = CliRunner().invoke(cli, ["--help"]).output
    assert all(name in out for name in COMMANDS)


@pytest.mark.parametrize("name", COMMANDS)
def test_every_command_help_shows_an_example_of_itself(name):
    result = CliRunner().invoke(cli, [name, "--help"])
    assert result.exit_code == 0
    _, sep, example = result.output.partition("Example:")
    assert sep, f"navrl {name} --help has no example"
    lines = [line.strip() for line in example.strip().splitlines() if line.strip()]
    assert lines and all(line.startswith(f"navrl {name}") for line in lines[:1])
