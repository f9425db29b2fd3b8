"""Learning commands: ``navkit train demos|cnn|drlvo|drl|all|ship`` and ``navkit bench learned``.

torch, gymnasium and stable-baselines3 are imported inside the commands, so that
``navkit --help`` stays instant.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

import typer

from navkit.cli.common import guarded, print_rows

DEFAULT_OUT = Path("navkit-train")  # the same default as navkit.learning.train

train_app = typer.Typer(no_args_is_help=True, help="Train the learned planners (demos, CNN, "
                        "PPO for DRL-VO and DRL), resumable; see docs/learning.md.")


def register(app: typer.Typer) -> None:
    app.add_typer(train_app, name="train")
    # ``navkit bench learned`` joins the bench group of the simulation commands
    from navkit.cli.sim_cmds import bench_app

    bench_app.command("learned")(bench_learned)


class _Progress:
    """A rich progress bar on a terminal; a line every ``every`` seconds otherwise."""

    def __init__(self, every: float = 30.0):
        self.every = every
        self.tty = sys.stdout.isatty()
        self._bar: Any = None
        self._tasks: dict[str, Any] = {}
        self._last = 0.0

    def __enter__(self) -> _Progress:
        if self.tty:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self._bar = Progress("[progress.description]{task.description}", BarColumn(),
                                 MofNCompleteColumn(), TimeElapsedColumn(),
                                 TimeRemainingColumn())
            self._bar.__enter__()
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._bar is not None:
            self._bar.__exit__(*exc)

    def __call__(self, done: float, total: float, desc: str) -> None:
        if self._bar is not None:
            if desc not in self._tasks:
                self._tasks[desc] = self._bar.add_task(desc, total=total)
            self._bar.update(self._tasks[desc], completed=done, total=total)
            return
        now = time.perf_counter()
        if now - self._last >= self.every or done >= total:
            self._last = now
            typer.echo(f"{time.strftime('%H:%M:%S')} {desc}: {int(done)}/{int(total)}")


_OUT = typer.Option(DEFAULT_OUT, "--out", help="working folder for data, checkpoints, logs")
_RESUME = typer.Option(True, "--resume/--no-resume", help="continue from the checkpoints in "
                       "--out (default) or start the stage over")
_NETWORK = typer.Option("compact", "--network", help="compact | paper")


@train_app.command("demos")
def train_demos(out: Path = _OUT,
                episodes: int = typer.Option(240, "--episodes", min=1),
                workers: int = typer.Option(2, "--workers", min=1),
                ) -> None:
    """Collect expert demonstrations (lobby, 34 pedestrians); resumes by shard."""
    from navkit.learning.train import stage_demos

    with _Progress() as prog:
        res = guarded(lambda: stage_demos(out, episodes, workers, prog))
    typer.echo(f"demos: {res['episodes']} episodes, {res['samples']} samples, "
               f"expert success {res['expert_success_clean']:.2f} (clean episodes), "
               f"{res['wall_s']:.0f} s")


def _cnn_config(network: str, epochs: int, budget_min: float | None) -> Any:
    from navkit.learning.train import CNNConfig

    return CNNConfig(network=network, epochs=epochs,
                     time_budget_s=None if budget_min is None else budget_min * 60.0)


def _ppo_config(network: str, steps: int, budget_min: float | None, n_envs: int,
                n_epochs: int) -> Any:
    from navkit.learning.train import PPOConfig

    return PPOConfig(network=network, total_steps=steps, n_envs=n_envs, n_epochs=n_epochs,
                     time_budget_s=None if budget_min is None else budget_min * 60.0)


@train_app.command("cnn")
def train_cnn_cmd(out: Path = _OUT, network: str = _NETWORK,
                  epochs: int = typer.Option(6, "--epochs", min=1),
                  budget_min: float | None = typer.Option(None, "--budget-min",
                                                          help="stop after this many minutes"),
                  resume: bool = _RESUME) -> None:
    """Supervised CNN on the demonstrations in --out."""
    from navkit.learning.train import train_cnn

    with _Progress() as prog:
        res = guarded(lambda: train_cnn(out, _cnn_config(network, epochs, budget_min),
                                        resume=resume, progress=prog, threads=1))
    best = res["best"] or {}
    typer.echo(f"cnn: {res['epochs_done']} epochs in {res['wall_s']:.0f} s; best epoch "
               f"{best.get('epoch')} success {best.get('success')}; {out / 'cnn' / 'best.pt'}")


@train_app.command("dagger")
def train_dagger_cmd(out: Path = _OUT,
                     rounds: int = typer.Option(3, "--rounds", min=1),
                     episodes: int = typer.Option(40, "--episodes", min=1,
                                                  help="learner-driven episodes per round"),
                     epochs: int = typer.Option(2, "--epochs", min=1,
                                                help="fine-tuning epochs per round"),
                     workers: int = typer.Option(2, "--workers", min=1,
                                                 help="collection processes"),
                     threads: int = typer.Option(1, "--threads", min=1,
                                                 help="torch threads of the fine-tuning"),
                     ) -> None:
    """DAgger rounds on the CNN in --out: the CNN drives, the expert labels, the CNN is
    fine-tuned; its best.pt is replaced only by a round that beats it on held-aside seeds."""
    from navkit.learning.train import DaggerConfig, train_dagger

    cfg = DaggerConfig(rounds=rounds, episodes=episodes, epochs=epochs)
    with _Progress() as prog:
        res = guarded(lambda: train_dagger(out, cfg, workers=workers, progress=prog,
                                           threads=threads))
    for r in res["rounds"]:
        typer.echo(f"round {r['round']}: {r['samples']} new samples ({r['samples_total']} in "
                   f"all), success {r['best']['success']:.2f}"
                   f"{' (new best)' if r['replaced_best'] else ''}")
    typer.echo(f"dagger: selected success {res['selected']['success']:.2f}; "
               f"{out / 'cnn' / 'best.pt'}")


def _ppo(kind: str, out: Path, network: str, steps: int, budget_min: float | None,
         n_envs: int, n_epochs: int, resume: bool) -> None:
    from navkit.learning.train import train_ppo

    with _Progress() as prog:
        res = guarded(lambda: train_ppo(out, kind, _ppo_config(network, steps, budget_min,
                                                               n_envs, n_epochs),
                                        resume=resume, progress=prog))
    best = res["best"] or {}
    typer.echo(f"{kind}: {res['steps']} steps in {res['wall_s']:.0f} s; best at step "
               f"{best.get('steps')} success {best.get('success')}; "
               f"{out / kind / 'best.pt'}")


_STEPS = typer.Option(2_000_000, "--steps", min=1, help="PPO environment steps")
_BUDGET = typer.Option(None, "--budget-min", help="stop after this many minutes")
_NENVS = typer.Option(1, "--envs", min=1, help="parallel environments (SubprocVecEnv)")
_EPOCHS = typer.Option(10, "--ppo-epochs", min=1, help="PPO epochs per rollout")


@train_app.command("drlvo")
def train_drlvo(out: Path = _OUT, network: str = _NETWORK, steps: int = _STEPS,
                budget_min: float | None = _BUDGET, envs: int = _NENVS,
                ppo_epochs: int = _EPOCHS, resume: bool = _RESUME) -> None:
    """PPO with the full DRL-VO reward, from the CNN weights."""
    _ppo("drlvo", out, network, steps, budget_min, envs, ppo_epochs, resume)


@train_app.command("drl")
def train_drl(out: Path = _OUT, network: str = _NETWORK, steps: int = _STEPS,
              budget_min: float | None = _BUDGET, envs: int = _NENVS,
              ppo_epochs: int = _EPOCHS, resume: bool = _RESUME) -> None:
    """PPO without the velocity-obstacle reward r_d (the DRL ablation)."""
    _ppo("drl", out, network, steps, budget_min, envs, ppo_epochs, resume)


@train_app.command("ship")
def train_ship(out: Path = _OUT,
               dest: Path | None = typer.Option(None, "--dest", help="default: the package's "
                                                "weights folder")) -> None:
    """Copy the best weights of each stage into the package, with manifest entries."""
    from navkit.learning.train import ship

    for p in guarded(lambda: ship(out, dest=dest)):
        typer.echo(f"shipped {p}")


@train_app.command("all")
def train_all(out: Path = _OUT, network: str = _NETWORK,
              episodes: int = typer.Option(240, "--episodes", min=1, help="demo episodes"),
              workers: int = typer.Option(2, "--workers", min=1, help="demo processes"),
              epochs: int = typer.Option(6, "--epochs", min=1, help="CNN epochs"),
              cnn_budget_min: float | None = typer.Option(20.0, "--cnn-budget-min"),
              dagger_rounds: int = typer.Option(0, "--dagger-rounds", min=0,
                                                help="DAgger rounds after the CNN (0: none; "
                                                "see docs/learning.md for what they gave)"),
              steps: int = _STEPS,
              ppo_budget_min: float | None = typer.Option(35.0, "--ppo-budget-min"),
              ppo_epochs: int = _EPOCHS,
              parallel: bool = typer.Option(True, "--parallel/--sequential",
                                            help="train drlvo and drl at the same time"),
              do_ship: bool = typer.Option(True, "--ship/--no-ship", help="copy the weights "
                                           "into the package when done"),
              resume: bool = _RESUME) -> None:
    """The whole pipeline: demos, cnn (and optional DAgger rounds; the CNN shipped then),
    drlvo and drl, shipping."""
    from navkit.learning.train import run_all

    with _Progress() as prog:
        times = guarded(lambda: run_all(
            out, episodes, workers, _cnn_config(network, epochs, cnn_budget_min),
            _ppo_config(network, steps, ppo_budget_min, 1, ppo_epochs), parallel_ppo=parallel,
            resume=resume, progress=prog, do_ship=do_ship, dagger_rounds=dagger_rounds))
    typer.echo("stage times: " + ", ".join(f"{k} {v:.0f}" for k, v in times.items()))


def bench_learned(fmt: str = typer.Option("table", "--format", help="table | json | csv"),
                  repeats: int = typer.Option(50, "--repeats", min=3),
                  env_steps: int = typer.Option(2000, "--env-steps", min=100),
                  workers: int = typer.Option(2, "--workers", min=1,
                                              help="SubprocVecEnv processes for the "
                                                   "throughput row (1: skip)")) -> None:
    """Inference ms of the networks and training-environment steps/s."""
    from navkit.learning.bench import bench_learned as run

    rows = run(repeats=repeats, env_steps=env_steps, workers=workers)
    if fmt == "json":  # each row keeps its own fields
        print_rows(rows, fmt)
        return
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    print_rows([{k: r.get(k, "") for k in keys} for r in rows], fmt)
