"""Demo stage of the engine: pour a few thousand discs into a box and let them settle.

Writes a picture (discs and contact-force chains), a time series (CSV), ParaView frames (VTU + .pvd), a final
snapshot and a manifest. The contact law is the paper's Table 1 with a softened modulus (E = 10 MPa instead of
55 GPa) so the demo runs in seconds; the time step is 0.2 x the engine's critical estimate.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from pavedem.dem.contact import ContactModel
from pavedem.dem.output import FrameWriter, write_csv
from pavedem.dem.world import World, place_discs
from pavedem.manifest import Timings, save_figure, write_manifest


def pour_discs(out: Path, seed: int, n: int, threads: int | None = None) -> dict:
    """Pour ``n`` discs (radius 2-4 mm, 2650 kg/m^3) into a 0.3 m wide box; return headline figures."""
    out = Path(out)
    timings = Timings()
    rng = np.random.default_rng(seed)
    width = 0.3
    radii = np.sort(rng.uniform(0.002, 0.004, n))[::-1]
    fill = np.pi * np.sum(radii**2) / 0.55  # loose fill area
    height = fill / width
    centres = place_discs(radii, (0.0, width, 0.02, 0.02 + height), seed=seed, max_attempts=20000)
    agg = ContactModel(emod=10e6, kratio=2.0, damping_n=0.2, damping_s=0.2, friction=0.7)
    wall = ContactModel(emod=10e6, kratio=2.0, damping_n=0.2, damping_s=0.2, friction=0.5)
    w = World(dt=1.0, threads=threads, record_walls_every=100, domain=(-0.05, width + 0.05, -0.05, 0.1 + 2 * height))
    w.set_contact("aggregate", "aggregate", agg)
    w.set_contact("aggregate", "wall", wall)
    w.add_discs(centres[:, 0], centres[:, 1], radii, density=2650.0)
    box = w.add_wall([[0.0, 0.02 + 2 * height], [0.0, 0.0], [width, 0.0], [width, 0.02 + 2 * height]], material="wall")
    dt = 0.2 * w.critical_dt()
    w.configure(dt=dt)
    frames = FrameWriter(out / "frames")
    series = {k: [] for k in ("t_s", "kinetic_J", "coordination", "floor_force_N", "bed_top_m", "wall_work_J")}

    def record(world: World) -> None:
        kt, kr = world.kinetic_energy()
        el = world.elements
        series["t_s"].append(world.time)
        series["kinetic_J"].append(kt + kr)
        series["coordination"].append(world.coordination_number())
        series["floor_force_N"].append(world.wall_state(box)["fy"])
        series["bed_top_m"].append(float(np.max(el[:, 1] + el[:, 2])))
        series["wall_work_J"].append(world.wall_state(box)["work"])

    t_end = 0.5
    steps = int(round(t_end / dt))
    every = max(1, steps // 60)
    frame_every = max(1, steps // 12)
    with timings("run"):
        done = 0
        frames(w)
        while done < steps:
            k = min(every, steps - done)
            w.run(steps=k)
            done += k
            record(w)
            if done % frame_every < every:
                frames(w)
    with timings("output"):
        write_csv(out / "timeseries.csv", series)
        w.save(out / "final.snapshot")
        png = out / "settled.png"
        draw_world(w, png, title=f"{n} discs poured into a box, t = {w.time:.2f} s")
    weight = float(np.sum(w.masses) * 9.81)
    figures = {
        "discs": n,
        "steps": w.step,
        "dt_s": dt,
        "coordination_number": w.coordination_number(),
        "box_load_over_weight": -series["floor_force_N"][-1] / weight if weight else float("nan"),
        "kinetic_energy_J": series["kinetic_J"][-1],
        "particle_steps_per_s": n * w.step / timings.seconds["run"],
        "threads": w.threads,
    }
    write_manifest(
        out,
        "pavedem demo (dem pour)",
        seed,
        {"n": n, "width_m": width, "t_end_s": t_end, "contact": agg.model_dump(), "wall": wall.model_dump()},
        timings,
        extra={"figures": figures},
    )
    figures["paths"] = {
        "png": str(png),
        "timeseries_csv": str(out / "timeseries.csv"),
        "pvd": str(out / "frames" / "particles.pvd"),
        "snapshot": str(out / "final.snapshot"),
    }
    return figures


def draw_world(w: World, path: Path, title: str = "", chains: bool = True) -> Path:
    """PNG of the elements (coloured by radius), walls and contact-force chains (width ~ force)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import EllipseCollection, LineCollection

    el = w.elements
    fig, ax = plt.subplots(figsize=(10, 6), dpi=120)
    d = 2 * el[:, 2]
    coll = EllipseCollection(
        d,
        d,
        np.zeros(len(el)),
        units="xy",
        offsets=el[:, :2],
        offset_transform=ax.transData,
        cmap="YlOrBr",
        edgecolors="0.3",
        linewidths=0.2,
    )
    coll.set_array(el[:, 2] * 1e3)
    ax.add_collection(coll)
    fig.colorbar(coll, ax=ax, label="radius [mm]", shrink=0.7)
    if chains:
        c = w.contacts()
        if len(c):
            pos = w.positions
            i, j = c[:, 0].astype(int), c[:, 1].astype(int)
            f = np.hypot(c[:, 4], c[:, 5])
            segs = np.stack([pos[i], pos[j]], axis=1)
            lw = 3.0 * f / max(f.max(), 1e-300)
            ax.add_collection(LineCollection(segs, linewidths=lw, colors="k", alpha=0.8))
    for k in range(w.n_walls):
        v = w.wall_vertices(k)
        ax.plot(v[:, 0], v[:, 1], color="tab:blue", lw=2)
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)
    return save_figure(fig, path, bbox_inches="tight")


def demo_stage(out: Path, seed: int, quick: bool) -> dict:
    """The engine's demo stage: 3000 discs (600 when ``quick``)."""
    t0 = time.perf_counter()
    figures = pour_discs(out, seed, 600 if quick else 3000)
    figures["seconds"] = time.perf_counter() - t0
    return figures
