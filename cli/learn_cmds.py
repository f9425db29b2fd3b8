"""Learning commands: ``navkit train demos|cnn|dagger|drlvo|drl|a1-rd|a1-rc|barn|all|ship``,
``navkit bench learned`` and ``navkit bench train``.

torch, gymnasium and stable-baselines3 are imported inside the commands, so that
``navkit --help`` stays instant.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

import typer

from navkit.cli.common import fail, guarded, print_rows

DEFAULT_OUT = Path("navkit-train")  # the same default as navkit.learning.pipeline
TRAIN_NETWORK = "cpu-set"  # the same default as navkit.learning.imitation

train_app = typer.Typer(no_args_is_help=True, help="Train the learned planners (demos, CNN, "
                        "DAgger, PPO for DRL-VO and DRL, PPO from scratch for A1-RD and "
                        "A1-RC), resumable; see docs/learning.md.")


def register(app: typer.Typer) -> None:
    app.add_typer(train_app, name="train")
    # ``navkit bench learned`` joins the bench group of the simulation commands
    from navkit.cli.sim_cmds import bench_app

    bench_app.command("learned")(bench_learned)
    bench_app.command("train")(bench_train_cmd)
    from navkit.cli.eval_cmds import plot_app

    plot_app.command("training")(plot_training_cmd)


class _Progress:
    """A rich progress bar on a terminal; otherwise a line to stderr every ``every`` seconds
    (done / total, rate, expected time left)."""

    def __init__(self, every: float = 30.0):
        self.every = every
        self.tty = sys.stdout.isatty()
        self._bar: Any = None
        self._tasks: dict[str, Any] = {}
        self._last = 0.0
        self._starts: dict[str, tuple[float, float]] = {}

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
        first = self._starts.setdefault(desc, (now, done))
        if now - self._last >= self.every or done >= total:
            self._last = now
            rate = (done - first[1]) / (now - first[0]) if now > first[0] else 0.0
            left = f", about {(total - done) / rate / 60:.0f} min left" if rate > 0 else ""
            typer.echo(f"{time.strftime('%H:%M:%S')} {desc}: {int(done)}/{int(total)} "
                       f"({rate:.1f}/s{left})", err=True)


_OUT = typer.Option(DEFAULT_OUT, "--out", help="working folder for data, checkpoints, logs")
_WORKERS = typer.Option(2, "--workers", min=1, help="processes for the trials")
_NETWORK = typer.Option(TRAIN_NETWORK, "--network",
                        help="cpu | cpu-near | cpu-set | compact | paper (paper: a GPU network)")


_DEMO_TRIALS = typer.Option(None, "--trials", min=1,
                            help="teacher-driven trials (default: the pipeline's)")


_DAGGER_TRIALS = typer.Option(None, "--trials", min=1,
                              help="learner-driven trials per DAgger round (default: the "
                                   "pipeline's)")


_DAGGER_KEEP = typer.Option(None, "--keep",
                            help="the DAgger policy handed on: best (the best selection score; "
                                 "the pipeline's default) | last (the last round's fit)")


_CROWD_ROUNDS = typer.Option(0, "--crowd-rounds", min=0,
                             help="DAgger rounds after --rounds in the lobby at 25-55 "
                                  "pedestrians, the learner driving")


_LOOKAHEAD_ROUNDS = typer.Option(None, "--lookahead-rounds", min=0,
                                 help="DAgger rounds after those whose labels at the "
                                      "learner's critical decisions come from lookahead in "
                                      "the simulation, the learner driving (default: the "
                                      "pipeline's)")


_TEACHER_VIEW = typer.Option("mht", "--teacher-view",
                             help="what the rvo teacher reads: mht (the learner's tracks) | "
                                  "ground-truth (the true pedestrians) | tracked-truth (the "
                                  "learner's tracks with their pedestrians' true states) | "
                                  "sensed-truth (the true pedestrians its tracks or its "
                                  "newest scan show)")


_CROSSINGS = typer.Option(0.0, "--crossings", min=0.0, max=1.0,
                          help="synthetic samples per decision: the decision with a "
                               "pedestrian on a collision course added, labelled by the "
                               "teacher (0: none)")


_STOP_WEIGHT = typer.Option(None, "--stop-weight", min=1.0,
                            help="weight of a stop label in the fits' loss (1: plain MSE; "
                                 "default: the pipeline's, 1); the DAgger rounds use the cnn "
                                 "stage's")


def _imitation(workers: int, **overrides: Any) -> Any:
    from navkit.learning.pipeline import ImitationConfig

    return guarded(lambda: ImitationConfig(
        workers=workers, **{k: v for k, v in overrides.items() if v is not None}))


def _stage(fn: Any) -> dict[str, Any]:
    with _Progress() as prog:
        return guarded(lambda: fn(prog))


def _best_line(name: str, res: dict[str, Any], out: Path) -> str:
    best = res.get("best") or {}
    return (f"{name}: {res.get('wall_s', 0.0):.0f} s; kept success {best.get('success')} "
            f"on {best.get('legs')} selection legs (lobby 35); {out / name / 'best.pt'}")


@train_app.command("demos")
def train_demos(out: Path = _OUT, trials: int | None = _DEMO_TRIALS,
                teacher_view: str = _TEACHER_VIEW, crossings: float = _CROSSINGS,
                workers: int = _WORKERS) -> None:
    """The teacher (rvo) drives labelled protocol trials in the training worlds."""
    from navkit.learning.pipeline import stage_demos

    res = _stage(lambda p: stage_demos(out, _imitation(workers, demo_trials=trials,
                                                       teacher_view=teacher_view,
                                                       crossings=crossings), p))
    typer.echo(f"demos: {res['trials']} trials, {res['samples']} samples, teacher success "
               f"{res['teacher_success']:.2f}, {res['wall_s']:.0f} s")


@train_app.command("cnn")
def train_cnn_cmd(out: Path = _OUT, epochs: int = typer.Option(6, "--epochs", min=1),
                  network: str = _NETWORK, stop_weight: float | None = _STOP_WEIGHT,
                  workers: int = _WORKERS) -> None:
    """The supervised CNN on the demonstrations in --out."""
    from navkit.learning.pipeline import stage_cnn

    res = _stage(lambda p: stage_cnn(out, _imitation(workers, cnn_epochs=epochs,
                                                     network=network,
                                                     stop_weight=stop_weight), p))
    typer.echo(_best_line("cnn", res, out))


@train_app.command("dagger")
def train_dagger_cmd(out: Path = _OUT, rounds: int | None = typer.Option(
                         None, "--rounds", min=1, help="plain rounds (default: the pipeline's)"),
                     crowd_rounds: int = _CROWD_ROUNDS,
                     lookahead_rounds: int | None = _LOOKAHEAD_ROUNDS,
                     trials: int | None = _DAGGER_TRIALS,
                     keep: str | None = _DAGGER_KEEP,
                     teacher_view: str = _TEACHER_VIEW, crossings: float = _CROSSINGS,
                     workers: int = _WORKERS) -> None:
    """DAgger rounds from the CNN in --out: the learner drives, the teacher labels."""
    from navkit.learning.pipeline import stage_dagger

    res = _stage(lambda p: stage_dagger(out, _imitation(workers, dagger_rounds=rounds,
                                                        dagger_crowd_rounds=crowd_rounds,
                                                        lookahead_rounds=lookahead_rounds,
                                                        dagger_trials=trials,
                                                        dagger_keep=keep,
                                                        teacher_view=teacher_view,
                                                        crossings=crossings), p))
    typer.echo(_best_line("dagger", res, out))


def _ppo_overrides(steps: int, keep: str | None) -> dict[str, Any]:
    """The PPOConfig overrides of the command line, checked before any stage runs."""
    from navkit.learning.ppo import PPOConfig

    overrides = {"total_steps": steps} | ({"keep": keep} if keep is not None else {})
    guarded(lambda: PPOConfig(**overrides))
    return overrides


def _ppo(kind: str, out: Path, steps: int, workers: int, teacher_view: str,
         keep: str | None) -> None:
    from navkit.learning.pipeline import PipelineConfig, stage_ppo

    cfg = PipelineConfig(imitation=_imitation(workers, teacher_view=teacher_view),
                         ppo=_ppo_overrides(steps, keep))
    res = _stage(lambda p: stage_ppo(out, kind, cfg, p))
    typer.echo(_best_line(kind, res, out))


_STEPS = typer.Option(300_000, "--steps", min=1, help="PPO environment steps")
_PPO_KEEP = typer.Option(None, "--keep",
                         help="the PPO policy handed on: best (the higher selection score "
                              "of the start and the last iteration; the default) | last (the "
                              "last iteration unless the start beats it by a margin the "
                              "selection legs resolve)")


@train_app.command("drlvo")
def train_drlvo(out: Path = _OUT, steps: int = _STEPS, teacher_view: str = _TEACHER_VIEW,
                keep: str | None = _PPO_KEEP, workers: int = _WORKERS) -> None:
    """PPO with the full DRL-VO reward, from the DAgger policy in --out."""
    _ppo("drlvo", out, steps, workers, teacher_view, keep)


@train_app.command("drl")
def train_drl(out: Path = _OUT, steps: int = _STEPS, teacher_view: str = _TEACHER_VIEW,
              keep: str | None = _PPO_KEEP, workers: int = _WORKERS) -> None:
    """PPO without the velocity-obstacle reward r_d (the DRL ablation)."""
    _ppo("drl", out, steps, workers, teacher_view, keep)


_A1_STEPS = typer.Option(300_000, "--steps", min=1, help="PPO environment steps (decisions "
                         "at 10 Hz)")


def _a1(kind: str, out: Path, steps: int, workers: int) -> None:
    from navkit.learning.pipeline import PipelineConfig, stage_a1

    cfg = PipelineConfig(imitation=_imitation(workers), a1_ppo={"total_steps": steps})
    command = "navkit " + " ".join(sys.argv[1:])
    res = _stage(lambda p: stage_a1(out, kind, cfg, p, command=command))
    typer.echo(_best_line(kind, res, out))


@train_app.command("a1-rd")
def train_a1_rd(out: Path = _OUT, steps: int = _A1_STEPS, workers: int = _WORKERS) -> None:
    """PPO from scratch for A1-RD (discrete actions); needs no other stage."""
    _a1("a1-rd", out, steps, workers)


@train_app.command("a1-rc")
def train_a1_rc(out: Path = _OUT, steps: int = _A1_STEPS, workers: int = _WORKERS) -> None:
    """PPO from scratch for A1-RC (continuous actions); needs no other stage."""
    _a1("a1-rc", out, steps, workers)


@train_app.command("barn")
def train_barn_cmd(out: Path = typer.Option(Path("navkit-train-barn"), "--out",
                                            help="working folder for data, checkpoints, logs"),
                   init: Path | None = typer.Option(None, "--init", help="weight file to start "
                                                    "from; default: the shipped drlvo-cpu-set.pt"),
                   rounds: int = typer.Option(2, "--rounds", min=0, help="DAgger rounds"),
                   epochs: int = typer.Option(2, "--epochs", min=1,
                                              help="epochs of the fit on the demonstrations"),
                   workers: int = _WORKERS,
                   do_ship: bool = typer.Option(False, "--ship/--no-ship", help="copy the kept "
                                                "file into the package as drlvo-barn-<network>.pt")
                   ) -> None:
    """Teach drlvo, deployed as in BARN (barn=true), in BARN's training worlds with a dwa
    teacher (demos, fit, DAgger rounds; resumable); see docs/barn.md."""
    from navkit.learning.barn_training import BarnTrainingConfig, ship_barn, train_barn
    from navkit.learning.weight_files import DEFAULT_NETWORK, default_weights

    cfg = BarnTrainingConfig(fit_epochs=epochs, dagger_rounds=rounds, workers=workers)
    start = init or default_weights("drlvo", DEFAULT_NETWORK)
    command = "navkit " + " ".join(sys.argv[1:])
    res = _stage(lambda p: train_barn(out, start, cfg, p, command=command))
    best = res["best"]
    typer.echo(f"barn: {res['wall_s']:.0f} s; kept {best['label']}: BARN score "
               f"{best['barn_score']:.4f} [{best['barn_score_low']:.4f}, "
               f"{best['barn_score_high']:.4f}] on {best['runs']} held-out training runs; "
               f"{out / 'best.pt'}")
    if do_ship:
        typer.echo(f"shipped {guarded(lambda: ship_barn(out))}")


@train_app.command("ship")
def train_ship(out: Path = _OUT,
               dest: Path | None = typer.Option(None, "--dest", help="default: the package's "
                                                "weights folder"),
               kinds: list[str] | None = typer.Option(None, "--kind",
                                                      help="ship only this stage's file "
                                                           "(repeatable; default: every "
                                                           "stage's)")) -> None:
    """Copy the kept weights of each stage into the package, with manifest entries."""
    from navkit.learning.pipeline import SHIPPED_KINDS, ship

    chosen = tuple(kinds) if kinds else SHIPPED_KINDS
    unknown = [k for k in chosen if k not in SHIPPED_KINDS]
    if unknown:
        fail([f"--kind {k}: not a stage that ships weights ({', '.join(SHIPPED_KINDS)})"
              for k in unknown])
    for p in guarded(lambda: ship(out, chosen, dest=dest)):
        typer.echo(f"shipped {p}")


@train_app.command("all")
def train_all(out: Path = _OUT, workers: int = _WORKERS, network: str = _NETWORK,
              demo_trials: int | None = typer.Option(None, "--demo-trials", min=1,
                                                     help="demonstration trials (default: "
                                                          "the pipeline's)"),
              dagger_rounds: int | None = typer.Option(None, "--dagger-rounds", min=0,
                                                       help="plain DAgger rounds (default: "
                                                            "the pipeline's)"),
              dagger_trials: int | None = typer.Option(None, "--dagger-trials", min=1,
                                                       help="learner-driven trials per "
                                                            "DAgger round (default: the "
                                                            "pipeline's)"),
              dagger_keep: str | None = typer.Option(None, "--dagger-keep",
                                                     help=_DAGGER_KEEP.help),
              crowd_rounds: int = _CROWD_ROUNDS,
              lookahead_rounds: int | None = _LOOKAHEAD_ROUNDS,
              teacher_view: str = _TEACHER_VIEW,
              crossings: float = _CROSSINGS,
              stop_weight: float | None = _STOP_WEIGHT,
              steps: int = _STEPS,
              ppo_keep: str | None = typer.Option(None, "--ppo-keep", help=_PPO_KEEP.help),
              a1_steps: int = typer.Option(300_000, "--a1-steps", min=1,
                                           help="PPO environment steps of each A1 stage"),
              do_ship: bool = typer.Option(True, "--ship/--no-ship", help="copy the weights "
                                           "into the package when done")) -> None:
    """The whole pipeline: demos, cnn, dagger, drlvo, drl, a1-rd, a1-rc (each resumed or
    skipped when done), then shipping; see docs/learning.md."""
    from navkit.learning.pipeline import PipelineConfig, run_all

    cfg = PipelineConfig(imitation=_imitation(workers, demo_trials=demo_trials,
                                              dagger_rounds=dagger_rounds,
                                              dagger_trials=dagger_trials,
                                              dagger_keep=dagger_keep,
                                              dagger_crowd_rounds=crowd_rounds,
                                              lookahead_rounds=lookahead_rounds,
                                              teacher_view=teacher_view,
                                              crossings=crossings, network=network,
                                              stop_weight=stop_weight),
                         ppo=_ppo_overrides(steps, ppo_keep),
                         a1_ppo={"total_steps": a1_steps})
    command = "navkit " + " ".join(sys.argv[1:])
    res = _stage(lambda p: run_all(out, cfg, p, do_ship=do_ship, command=command))
    typer.echo("stage wall times: " + ", ".join(
        f"{k} {v['wall_s']:.0f} s" for k, v in res["stages"].items() if v["wall_s"]))
    for p in res.get("shipped", []):
        typer.echo(f"shipped {p}")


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


def bench_train_cmd(fmt: str = typer.Option("table", "--format", help="table | json | csv"),
                    legs: int | None = typer.Option(
                        None, "--legs", min=1, help="legs per trial (default: the pipeline's)"),
                    workers: int = typer.Option(2, "--workers", min=1)) -> None:
    """Throughput of the training stages: DAgger collection, imitation fit, PPO iterations
    (environment steps/s with updates, update ms per sample)."""
    from navkit.learning.bench import bench_train

    rows = guarded(lambda: bench_train(legs=legs, workers=workers))
    print_rows(rows, fmt)


def plot_training_cmd(directory: Path = typer.Argument(..., help="a training folder (--out of "
                                                        "navkit train)"),
                      out: Path = typer.Option(..., "--out", help="image file "
                                               "(.png/.pdf/.svg)")) -> None:
    """Learning curves of every stage (success, collision, return, speed against
    environment steps) from the logs the stages wrote."""
    from navkit.report.training import plot_training

    typer.echo(f"wrote {guarded(lambda: plot_training(directory, out))}")
