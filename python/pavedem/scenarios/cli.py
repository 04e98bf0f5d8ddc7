"""``pavedem run``: run a scenario file and write its run record."""

from __future__ import annotations

from pathlib import Path

import typer


def run_command(
    file: Path | None = typer.Argument(None, help="Scenario file (TOML).", show_default=False),
    set_: list[str] = typer.Option([], "--set", help="Override a key: --set stages[1].lift_speed=0.05 (repeatable)."),
    out: Path = typer.Option(Path("runs"), "--out", "-o", help="Folder that receives the run record."),
    threads: int | None = typer.Option(None, "--threads", min=1, help="Worker threads (default: all cores)."),
    resume: Path | None = typer.Option(None, "--resume", help="Continue an interrupted run from its .partial folder."),
    check: bool = typer.Option(False, "--check", help="Only validate the file (and its database), run nothing."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bars."),
) -> None:
    """Run a scenario FILE and write its run record (manifest, series, frames, snapshots, figures).

    A scenario with problems is refused before anything runs (exit 2, one line naming the first problem and
    how many more); a failed simulation exits 1.
    """
    from pavedem.dem.world import SimulationError
    from pavedem.errors import BadInputError, RuntimeFailure
    from pavedem.scenarios.runner import resume_scenario, run_scenario
    from pavedem.scenarios.schema import load_scenario

    if (file is None) == (resume is None):
        raise BadInputError("give a scenario FILE, or --resume DIR to continue an interrupted run")
    try:
        if resume is not None:
            record = resume_scenario(resume, threads=threads, progress=not quiet)
        else:
            assert file is not None  # exactly one of the two (checked above)
            scenario = load_scenario(file, overrides=set_)
            if check:
                typer.echo(f"{file}: valid ({len(scenario.stages)} stages, hash {scenario.hash()[:12]})")
                return
            record = run_scenario(scenario, out, threads=threads, progress=not quiet)
    except SimulationError as exc:
        raise RuntimeFailure(
            f"simulation failed: {' '.join(str(exc).split())}",
            file or resume,
            "check the scenario's time step, stiffness and velocities (the .partial record keeps the stages done)",
        ) from None
    typer.echo(f"run record: {record.path}")
    for key, value in record.figures.items():
        if isinstance(value, float):
            typer.echo(f"  {key}: {value:.6g}")
        elif isinstance(value, (int, str)):
            typer.echo(f"  {key}: {value}")
