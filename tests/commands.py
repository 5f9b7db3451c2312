"""Every command of the ``fingers`` CLI, read from its click group, so that
coverage tests follow the CLI instead of a list kept by hand."""

import click

from frictional_fingers.cli import cli


def cli_commands() -> set[str]:
    """ "run", "resume", ..., and a group's commands as "figure fig9"."""
    names = set()
    for name, command in cli.commands.items():
        if isinstance(command, click.Group):
            names |= {f"{name} {sub}" for sub in command.commands}
        else:
            names.add(name)
    return names
