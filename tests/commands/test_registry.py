"""The command registry (tdbs/commands/): a command added from outside the package runs."""

import argparse

import pytest

from tdbs.cli import main
from tdbs.commands import Command, commands, register


def test_a_toy_command_registered_from_outside_runs_with_its_arguments(capsys, monkeypatch):
    import tdbs.commands as registry

    monkeypatch.setattr(registry, "_registered", {})   # leave no toy behind
    seen = {}

    def arguments(p: argparse.ArgumentParser) -> None:
        p.add_argument("word")
        p.add_argument("--times", type=int, default=1)

    def run(args) -> int:
        seen["args"] = (args.word, args.times)
        print(args.word * args.times)
        return 42

    register(Command("toy", help="say a word", example="tdbs toy hi --times 2",
                     docs="docs/architecture.md", arguments=arguments, run=run))
    assert "toy" in commands()
    assert main(["toy", "hi", "--times", "3"]) == 42
    assert seen["args"] == ("hi", 3)
    assert capsys.readouterr().out == "hihihi\n"
    with pytest.raises(SystemExit):
        main(["toy", "--help"])
    assert "example:\n  tdbs toy hi --times 2" in capsys.readouterr().out


def test_register_takes_only_commands():
    with pytest.raises(TypeError, match="Command"):
        register(lambda args: 0)
