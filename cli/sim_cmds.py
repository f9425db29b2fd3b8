"""Simulation commands: ``navkit sim`` and ``navkit bench sim``."""

from __future__ import annotations

from pathlib import Path

import typer

from navkit.cli.common import StageProgress, choose, fail, guarded, print_rows, world_name

bench_app = typer.Typer(no_args_is_help=True, help="Benchmarks (printed, never asserted).")


def register(app: typer.Typer) -> None:
    app.command("sim")(sim)
    bench_app.command("sim")(bench_sim)
    app.add_typer(bench_app, name="bench")


def sim(world: str = typer.Option("lobby", "--world", help="built-in world name or file"),
        peds: int | None = typer.Option(None, "--peds", min=0, help="crowd size"),
        steps: int = typer.Option(400, "--steps", min=1, help="steps of dt seconds"),
        seed: int = typer.Option(0, "--seed", min=0),
        out: Path | None = typer.Option(None, "--out", help="animation to write (.gif or .mp4)"),
        every: int = typer.Option(2, "--every", min=1, help="draw every n-th step"),
        progress: bool = typer.Option(True, "--progress/--no-progress",
                                      help="progress of the steps and the frames on stderr"),
        ) -> None:
    """Run the crowd with the robot following its global path (no avoidance)."""
    from navkit.cli.results import progress_interval
    from navkit.sim.autopilot import Autopilot
    from navkit.sim.engine import Simulation
    from navkit.world.catalog import load_world

    sc = guarded(lambda: load_world(world_name(world)))
    simulation = guarded(lambda: Simulation(sc, peds=peds, seed=seed))
    snap = guarded(simulation.reset)
    pilot = Autopilot(simulation)
    frames = [snap]
    contacts = 0
    shown = StageProgress(progress_interval()) if progress else None
    for k in range(steps):
        snap = simulation.step(*pilot.command(snap))
        contacts += len(snap.collisions)
        if out is not None and (k + 1) % every == 0:
            frames.append(snap)
        if shown is not None:
            shown("steps", k + 1, steps)
    typer.echo(f"{sc.name}: {simulation.n_peds} pedestrians, {steps} steps "
               f"({steps * simulation.dt:.1f} s), goals reached: {pilot.goal_index}, "
               f"robot contacts: {contacts}")
    if out is not None:
        if out.suffix.lower() not in (".gif", ".mp4"):
            fail([f"--out {out}: expected a .gif or .mp4 file"])
        from navkit.report.drawing import save_animation

        save_animation(simulation.static_map, frames, simulation.robot_spec.radius, out,
                       fps=max(1, round(1.0 / (simulation.dt * every))), path=pilot.path,
                       title=f"{sc.name}, {simulation.n_peds} pedestrians", progress=shown)
        typer.echo(f"wrote {out} ({len(frames)} frames)")
    if shown is not None:
        shown.close()


def bench_sim(world: str = typer.Option("lobby", "--world"),
              peds: str = typer.Option("5,25,55", "--peds", help="comma-separated crowd sizes"),
              steps: int = typer.Option(2000, "--steps", min=10),
              fmt: str = typer.Option("table", "--format", help="table | json | csv")) -> None:
    """Steps per second and real-time factor of the full simulation step, one core."""
    from navkit.sim.bench import bench_sim as run
    from navkit.world.catalog import load_world

    fmt = choose(fmt, ("table", "json", "csv"), "--format")
    sc = guarded(lambda: load_world(world_name(world)))
    sizes = guarded(lambda: [int(p) for p in peds.split(",") if p.strip()])
    print_rows(run(sc, sizes, steps=steps), fmt)
