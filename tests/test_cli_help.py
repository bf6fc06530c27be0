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


def example_lines(command) -> list[str]:
    """The example lines of a command's (or the group's) help epilog."""
    _, sep, text = (command.epilog or "").partition("Example:")
    return [line.strip() for line in text.splitlines() if line.strip().startswith("navrl ")]


def shortened(argv: list[str]) -> list[str]:
    """An example's arguments with its budget cut to a few episodes, steps or frames: what
    the example does, in seconds."""
    argv = list(argv)
    budget = {"train": ("--episodes", "2"), "eval": ("--episodes", "2"),
              "sweep": ("--episodes", "2"), "render": ("--steps", "30")}.get(argv[0])
    if budget is None:
        return argv
    for flag, value in (budget, ("--steps", "300")):
        if flag in argv:
            argv[argv.index(flag) + 1] = value if argv[0] != "render" else budget[1]
            return argv
    return argv + list(budget)


def test_shortening_keeps_the_example_and_cuts_its_budget():
    assert shortened(["train", "a", "--episodes", "200"]) == ["train", "a", "--episodes", "2"]
    assert shortened(["train", "a", "--steps", "2000000"]) == ["train", "a", "--steps", "300"]
    assert shortened(["train", "a"]) == ["train", "a", "--episodes", "2"]
    assert shortened(["render", "a", "--case", "3"]) == ["render", "a", "--case", "3",
                                                         "--steps", "30"]
    assert shortened(["check", "a"]) == ["check", "a"]
    assert shortened(["sweep", "smoke", "--episodes", "20"]) == ["sweep", "smoke", "--episodes",
                                                                 "2"]


@pytest.mark.slow
def test_every_example_works_when_pasted_in_an_empty_folder(tmp_path, capsys, monkeypatch):
    import shlex

    from support import run_navrl

    monkeypatch.chdir(tmp_path)  # no worlds/ here: the examples use bundled names
    lines = [line for name in COMMANDS for line in example_lines(cli.commands[name])] + \
        example_lines(cli)
    # train first: plot and resume read the run folders the train examples write
    lines.sort(key=lambda line: line.split()[1] != "train")
    assert len(lines) >= len(COMMANDS) + 3
    for line in lines:
        argv = shortened(shlex.split(line)[1:])
        code, out, err = run_navrl(argv, capsys)
        assert code == 0, f"{line}: {err}"
        if "--out" in argv and argv[0] != "train":
            assert (tmp_path / argv[argv.index("--out") + 1]).stat().st_size > 0, line
