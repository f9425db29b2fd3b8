"""The ``navkit`` command line (typer). Each command module registers its own commands.

Exit statuses (docs/cli.md): 0 done; 1 the command ran and its answer is "no" (``validate``
found problems in a file); 2 bad input or usage (an unknown option, world, planner,
parameter, store or file), with one ``error: ...`` line per problem; 130 interrupted.
"""

from __future__ import annotations

import sys
from typing import Any

import typer
from typer.core import TyperGroup

try:  # typer >= 0.22 carries its own copy of click
    from typer._click import exceptions as click_exc
except ImportError:  # pragma: no cover - older typer on top of click
    from click import exceptions as click_exc

from navkit.cli import eval_cmds, learn_cmds, planner_cmds, sim_cmds, track_cmd, world_cmds

#: click's Abort (Ctrl-C at a prompt); typer's vendored click keeps it outside ``exceptions``
_ABORT = getattr(click_exc, "Abort", typer.Abort)


class NavkitGroup(TyperGroup):
    """The top-level group: click's own usage errors are reported like navkit's
    (``error: ...``, status 2), so that every error line has one prefix."""

    def main(self, args: Any = None, prog_name: str | None = None,
             complete_var: str | None = None, standalone_mode: bool = True,
             **extra: Any) -> Any:
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        try:
            rv = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except click_exc.NoArgsIsHelpError as exc:
            exc.show()
            sys.exit(exc.exit_code)
        except click_exc.UsageError as exc:
            if exc.ctx is not None:
                typer.echo(exc.ctx.get_usage(), err=True)
            typer.echo(f"error: {exc.format_message()}", err=True)
            if exc.ctx is not None:
                typer.echo(f"Try '{exc.ctx.command_path} --help' for help.", err=True)
            sys.exit(exc.exit_code)
        except click_exc.ClickException as exc:
            typer.echo(f"error: {exc.format_message()}", err=True)
            sys.exit(exc.exit_code)
        except _ABORT:
            typer.echo("aborted", err=True)
            sys.exit(130)
        sys.exit(rv if isinstance(rv, int) else 0)


app = typer.Typer(cls=NavkitGroup, no_args_is_help=True, add_completion=False,
                  help="navkit: compare local planners for mobile robots in dense crowds.")
world_cmds.register(app)
sim_cmds.register(app)
eval_cmds.register(app)
track_cmd.register(app)
planner_cmds.register(app)
learn_cmds.register(app)


def main() -> None:
    """Console-script entry point."""
    app()
