"""Figures from stored runs: ``plot histograms``, ``plot trajectories`` and ``render`` (an
animation of one stored leg, re-simulated)."""

from __future__ import annotations

from pathlib import Path

import typer

from navkit.cli.common import StageProgress, choose, fail
from navkit.cli.results import STORE_HELP, guard, note, open_store, progress_interval

plot_app = typer.Typer(no_args_is_help=True, help="Figures from stored runs.")


def _check_image(out: Path, kinds: tuple[str, ...] = (".png", ".pdf", ".svg")) -> None:
    if out.suffix.lower() not in kinds:
        fail([f"--out {out}: expected a {' / '.join(kinds)} file"])


def plot_histograms(runs: list[str] = typer.Argument(None, help="run ids or labels (default: "
                                                                 "all runs of lobby, 35 peds)"),
                    out: Path = typer.Option(..., "--out", help="image file (.png/.pdf/.svg)"),
                    layout: str = typer.Option("grouped", "--layout",
                                               help="grouped (one chart, a bar per planner) | "
                                                    "panels (one panel per planner, as the "
                                                    "paper's Fig. 6)"),
                    store: Path | None = typer.Option(None, "--store", help=STORE_HELP)
                    ) -> None:
    """The paper's Fig. 6: linear velocity (0.1 m/s bins) and |w|/w_max (0.25 bins)."""
    from navkit.report.histograms import histogram_series, histogram_title, save_histograms

    _check_image(out)
    layout = choose(layout, ("grouped", "panels"), "--layout")
    st = open_store(store, create=False)
    with st:
        if runs:
            ids = guard(lambda: st.resolve(list(runs)))
        else:
            infos = guard(st.runs)
            ids = [r.run_id for r in infos if r.config.world == "lobby" and r.config.peds == 35
                   and r.legs] or [r.run_id for r in infos if r.legs]
        if not ids:
            fail(["no stored runs to plot; run `navkit eval` first"])
        series = guard(lambda: histogram_series(st, ids))
        title = histogram_title([st.config(i) for i in ids])
    save_histograms(series, out, title=title, layout=layout)
    note(f"wrote {out} ({len(series)} runs)")


def plot_trajectories(run: str = typer.Argument(..., help="run id or label"),
                      trial: int = typer.Option(0, "--trial", min=0),
                      out: Path = typer.Option(..., "--out", help="image file"),
                      store: Path | None = typer.Option(None, "--store", help=STORE_HELP)
                      ) -> None:
    """The robot's paths of one trial on the map, coloured by leg outcome."""
    from navkit.report.trajectories import save_trajectories

    _check_image(out)
    st = open_store(store, create=False)
    with st:
        run_id = guard(lambda: st.resolve([run]))[0]
        n = guard(lambda: save_trajectories(st, run_id, trial, out))
    note(f"wrote {out} ({n} legs)")


def render_cmd(run: str = typer.Argument(..., help="run id or label"),
               trial: int = typer.Option(0, "--trial", min=0),
               leg: int = typer.Option(0, "--leg", min=0),
               out: Path = typer.Option(..., "--out", help="animation file (.gif or .mp4)"),
               every: int = typer.Option(2, "--every", min=1, help="draw every n-th step"),
               store: Path | None = typer.Option(None, "--store", help=STORE_HELP),
               progress: bool = typer.Option(True, "--progress/--no-progress",
                                             help="progress bar")) -> None:
    """Animate one stored leg (re-simulated from the stored configuration)."""
    from navkit.report.render import render_stored_leg

    if out.suffix.lower() not in (".gif", ".mp4"):
        fail([f"--out {out}: expected a .gif or .mp4 file"])
    st = open_store(store, create=False)
    with st:
        run_id = guard(lambda: st.resolve([run]))[0]
        asked = next((r.trials for r in guard(st.runs) if r.run_id == run_id), 0)
        if trial >= asked:
            fail([f"--trial {trial}: run {run_id} has trials 0..{asked - 1}"])
        shown = StageProgress(progress_interval()) if progress else None
        try:
            info = guard(lambda: render_stored_leg(st, run_id, trial, leg, out, every, shown))
        finally:
            if shown is not None:
                shown.close()
    msg = f"wrote {out} ({info['frames']} frames; leg outcome: {info['outcome']})"
    if info["stored_outcome"] and info["stored_outcome"] != info["outcome"]:
        msg += f"; warning: the stored outcome was {info['stored_outcome']}"
    note(msg)


__all__ = ["plot_app", "plot_histograms", "plot_trajectories", "render_cmd"]
