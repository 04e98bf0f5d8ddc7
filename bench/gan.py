"""Benchmark of GAN training: throughput, share of the machine's matmul FLOP/s, wall time to pass the marks.

    PYTHONPATH=python python bench/gan.py [--source DB_OR_ANALYSIS] [--threads 2] [--max-minutes 20]
    PYTHONPATH=python python bench/gan.py --baselines 6 [--threads 1]   # equal-budget model comparison

Prints one line::

    critic_images_per_s=... flops_share=... minutes_to_pass=...

* ``critic_images_per_s``: real images through the critic per second of training (each critic step also
  scores as many fakes and interpolates, see :mod:`pavedem.gan.trainer`);
* ``flops_share``: FLOPs of one training step (matmuls and convolutions, counted at the dispatcher by
  :func:`_gan_perf.count_flops`) times steps per second, over the FLOP/s of a 1024 x 1024 float32
  matmul measured with the same thread count;
* ``minutes_to_pass``: training wall time (at most the ``steps`` of the configuration, 750 by default;
  validation excluded) to the first checkpoint whose validation passes the marks of :mod:`pavedem.gan.validate`
  (GA KS per class, abrasion effect, classifier ratio); ``inf`` when none passes within ``--max-minutes``
  (``--keep-going`` validates the later checkpoints too). The process CPU time of the training is printed too
  (``# cpu_min``), so a run on a shared machine can be judged. Checkpoints are validated every 100 steps up to
  step 1000, then every 250 (``--validate-every``). Each log line has the step, training wall and CPU minutes,
  the classes within the GA allowance, the worst KS over its allowance, the abrasion check and the generated
  before-minus-after median GA per size class.

``--baselines M`` trains acwgan-gp, wgan-gp, dcgan and acgan for about ``M`` minutes of training wall time each
(same networks and batch; each model's own optimiser defaults; as many steps as fit in ``M`` minutes at the
speed of 5 probe steps, the learning rate decaying linearly to 0 over them), validates them together and prints,
per comparison figure, each model's value and the winner (``report.json`` of the comparison has everything).

Without ``--source`` the labelled sample set is generated and analysed first (``pavedem samples generate``).
``--record`` also writes the figures (and the per-checkpoint log) as a JSON record under ``bench/records/``
(``bench/_record.py``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _gan_perf import count_flops, matmul_flops_per_s  # noqa: E402
from _record import add_record_options, write_record  # noqa: E402


def schedule(spec: str):
    """``"250"``: every 250 steps; ``"100:1000,250"``: every 100 steps up to step 1000, then every 250."""
    parts = []
    for item in str(spec).split(","):
        every, _, until = item.partition(":")
        parts.append((int(every), int(until) if until else None))
    if any(e <= 0 for e, _ in parts) or any(u is None for _, u in parts[:-1]) or parts[-1][1] is not None:
        raise ValueError(f"bad validation schedule {spec!r}: 'N' or 'N:STEP,...,M'")

    def chunk(step: int) -> int:
        for every, until in parts:
            if until is None or step < until:
                return min(every, until - step) if until is not None else every
        return parts[-1][0]

    return chunk


def _train_for(trainer, minutes: float, chunk, on_chunk=None) -> tuple[float, float]:
    """Train in chunks (``chunk`` steps, or ``chunk(step)``) for ``minutes`` of training wall time; (wall_s, cpu_s)."""
    wall = cpu = 0.0
    size = chunk if callable(chunk) else (lambda step: chunk)
    while wall < minutes * 60 and trainer.step < trainer.cfg.steps:  # the learning rate reaches 0 at cfg.steps
        t0, c0 = time.perf_counter(), time.process_time()
        trainer.run(until=min(trainer.step + size(trainer.step), trainer.cfg.steps), progress=False)
        wall += time.perf_counter() - t0
        cpu += time.process_time() - c0
        if on_chunk is not None and on_chunk(wall, cpu):
            break
    return wall, cpu


def baselines(args, cfg_over: dict, source: Path, tdata, out: Path) -> None:
    from pavedem.gan.config import TrainConfig
    from pavedem.gan.models import MODELS
    from pavedem.gan.trainer import Trainer
    from pavedem.gan.validate import validate

    paths = []
    for model in ["acwgan-gp"] + [m for m in MODELS if m != "acwgan-gp"]:
        cfg = TrainConfig.from_dict(
            {**cfg_over, "model": model, "seed": args.seed, "threads": args.threads}, "--config"
        )
        probe = Trainer(cfg, tdata)
        probe.train_step()
        t0 = time.perf_counter()
        for _ in range(5):
            probe.train_step()
        # as many steps as fit in the budget, every model's learning rate decaying to 0 within it (so none is
        # judged in the middle of a large-step phase)
        steps = max(10, int(args.baselines * 60 / ((time.perf_counter() - t0) / 5)))
        trainer = Trainer(TrainConfig(**{**vars(cfg), "steps": steps, "lr_decay": True}), tdata)
        wall, cpu = _train_for(trainer, 1.5 * args.baselines, 50)
        paths.append(trainer.save(out / f"{model}.pt"))
        print(f"# {model}: steps={trainer.step} train_min={wall / 60:.1f} cpu_min={cpu / 60:.1f}", flush=True)
    rep = validate(paths, source, out / "comparison", n_per_class=args.n_per_class, seed=args.seed)
    ms = rep["models"]
    figures = {
        "pooled GA KS (lower)": lambda m: m["pooled"]["ga"]["ks"],
        "pooled Form2D KS (lower)": lambda m: m["pooled"]["form2d"]["ks"],
        "pooled sphericity KS (lower)": lambda m: m["pooled"]["sphericity_diameter"]["ks"],
        "pooled aspect ratio KS (lower)": lambda m: m["pooled"]["aspect_ratio"]["ks"],
        "precision (higher)": lambda m: (m["prdc_descriptors"] or {}).get("precision"),
        "recall (higher)": lambda m: (m["prdc_descriptors"] or {}).get("recall"),
        "coverage (higher)": lambda m: (m["prdc_descriptors"] or {}).get("coverage"),
        "Frechet classifier features (lower)": lambda m: m["frechet_classifier_features"],
        "acceptance (higher)": lambda m: m["acceptance"],
        "classifier accuracy (higher)": lambda m: m.get("classifier", {}).get("accuracy_generated"),
        "max per-class GA KS / 2 KS_ref (lower)": lambda m: (
            max(v["ga"]["ks"] / (2 * v["ga"]["ks_ref"]) for v in m["per_class"].values()) if "per_class" in m else None
        ),
        "memorisation ratio (closest to 1)": lambda m: m["memorisation"]["ratio_to_holdout"],
    }  # fmt: skip
    names = list(ms)
    table = {}
    print("| figure | " + " | ".join(names) + " | winner |")
    print("|---|" + "---|" * (len(names) + 1))
    for fig, f in figures.items():
        vals = {n: f(ms[n]) for n in names}
        ok = {n: v for n, v in vals.items() if v is not None and math.isfinite(v)}
        if "closest to 1" in fig:
            win = min(ok, key=lambda n: abs(math.log(ok[n]))) if ok else "-"
        else:
            win = (max if "higher" in fig else min)(ok, key=ok.get) if ok else "-"
        cells = " | ".join("-" if v is None else f"{v:.3f}" for v in vals.values())
        print(f"| {fig} | {cells} | {win} |")
        table[fig] = {**{n: (None if v is None else round(float(v), 4)) for n, v in vals.items()}, "winner": win}
    ab = ms["acwgan-gp"]["abrasion_effect"]
    print(f"# abrasion effect in every size class: acwgan-gp {ab['generated_all_classes']}, acgan "
          f"{ms['acgan']['abrasion_effect']['generated_all_classes']}, real {ab['real_all_classes']}; "
          f"report {out / 'comparison'}")  # fmt: skip
    if args.record:
        write_record("gan_baselines", {"minutes_per_model": args.baselines, "threads": args.threads, "seed": args.seed,
                                       "comparison": table}, args.record_dir)  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--source", type=Path, help="database file or analysis folder (default: the generated sample set)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--max-minutes", type=float, default=20.0)
    ap.add_argument("--validate-every", type=str, default="100:1000,250",
                    help="generator steps between validations: N, or a schedule 'N:STEP,M' (every N up to STEP, "
                    "then every M; default: every 100 to step 1000, then every 250)")  # fmt: skip
    ap.add_argument("--n-per-class", type=int, default=500, help="generated images per class in each validation")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--compare-raw", action="store_true",
                    help="with ema > 0, also validate the trained (not averaged) generator at every checkpoint "
                    "(a log line with raw=true)")  # fmt: skip
    ap.add_argument("--keep-going", action="store_true",
                    help="validate every checkpoint to the end of training instead of stopping at the first "
                    "that passes")  # fmt: skip
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--config", type=str, default="{}", help="JSON overrides of TrainConfig (e.g. '{\"dim\": 32}')")
    ap.add_argument("--baselines", type=float, default=None, metavar="MINUTES",
                    help="compare the four models, each trained this many minutes, instead of the time-to-pass "
                    "run")  # fmt: skip
    add_record_options(ap)
    args = ap.parse_args()

    import torch
    from pavedem.gan.checkpoint import write_checkpoint
    from pavedem.gan.config import TrainConfig
    from pavedem.gan.data import training_set
    from pavedem.gan.trainer import Trainer
    from pavedem.gan.validate import validate

    torch.set_num_threads(args.threads)
    out = args.out or Path(tempfile.mkdtemp(prefix="pavedem_bench_gan_"))
    source = args.source
    if source is None:
        from pavedem.imaging.analyze import run_analysis
        from pavedem.imaging.synthetic import generate_samples

        generate_samples(out / "samples", seed=args.seed)
        run_analysis(out / "samples", out / "analysis", overlays=False, progress=False)
        source = out / "analysis"

    cfg_over = json.loads(args.config)
    # rendering keys of --config go to the data, the rest to TrainConfig
    render = {k: cfg_over.pop(k) for k in ("blur", "max_size_ratio") if k in cfg_over}
    # the default split (split seed 0) and rendering, as `pavedem gan train`
    data, train, hold = training_set(source, **render)
    tdata = data.subset(train)
    if args.baselines is not None:
        baselines(args, cfg_over, source, tdata, out)
        return
    cfg = TrainConfig.from_dict({**cfg_over, "seed": args.seed, "threads": args.threads}, "--config")
    probe = Trainer(cfg, tdata)
    probe.train_step()  # warm-up
    flops_per_step = count_flops(probe.train_step)
    matmul = matmul_flops_per_s()
    del probe
    print(
        f"# threads={args.threads} matmul_gflops={matmul / 1e9:.1f} gflop_per_step={flops_per_step / 1e9:.2f}",
        flush=True,
    )

    trainer = Trainer(cfg, tdata)
    state = {"minutes_to_pass": math.inf}
    log = []

    def summary(ck: Path, folder: str) -> dict:
        """Validate checkpoint ``ck`` into ``out/folder``; the figures of one log line."""
        rep = validate([ck], source, out / folder, n_per_class=args.n_per_class, seed=args.seed, tsne=False)
        p = rep["pass"]
        ks = rep["models"][trainer.cfg.model]["per_class"]
        ab = rep["models"][trainer.cfg.model]["abrasion_effect"]["per_size_class"]  # before - after median GA
        return {"passed": p["passed"], "classifier_ratio": round(p["classifier_ratio"], 3),
                "ga_ks_worst_ratio": round(max(v["ga"]["ks"] / (2 * v["ga"]["ks_ref"]) for v in ks.values()), 3),
                "ga_classes_ok": sum(p["ga_ks_within_2x_reference"].values()),
                "abrasion_ok": p["abrasion_effect_ok"],
                "gen_ga_gap": [round(v["gen_before"] - v["gen_after"], 2) for v in ab.values()]}  # fmt: skip

    def check(wall, cpu):
        v0 = time.perf_counter()
        ck = trainer.save(out / "checkpoints" / f"step_{trainer.step:06d}.pt")
        figures = summary(ck, f"validation_{trainer.step:06d}")
        log.append({"step": trainer.step, "train_min": round(wall / 60, 2), "cpu_min": round(cpu / 60, 2),
                    **figures, "validate_s": round(time.perf_counter() - v0, 1)})  # fmt: skip
        print(json.dumps(log[-1]), flush=True)
        if args.compare_raw and trainer.G_ema is not None:
            raw = {k: v for k, v in trainer.state_dict().items() if k != "generator_ema"}
            raw["config"] = {**raw["config"], "ema": 0.0}
            rp = write_checkpoint(raw, out / "checkpoints" / f"raw_{trainer.step:06d}.pt")
            raw_figures = summary(rp, f"validation_raw_{trainer.step:06d}")
            print(json.dumps({"step": trainer.step, "raw": True, **raw_figures}), flush=True)
        if figures["passed"] and math.isinf(state["minutes_to_pass"]):
            state["minutes_to_pass"] = wall / 60
        return figures["passed"] and not args.keep_going

    train_s, cpu_s = _train_for(trainer, args.max_minutes, schedule(args.validate_every), check)
    steps_per_s = trainer.step / train_s
    images_per_s = steps_per_s * trainer.cfg.n_critic * trainer.cfg.batch
    share = flops_per_step * steps_per_s / matmul
    print(f"# steps={trainer.step} train_s={train_s:.0f} cpu_min={cpu_s / 60:.1f} out={out}")
    print(
        f"critic_images_per_s={images_per_s:.1f} flops_share={share:.3f} minutes_to_pass={state['minutes_to_pass']:.2f}"
    )
    if args.record:
        write_record("gan", {
            "threads": args.threads, "seed": args.seed, "config": json.loads(args.config), "steps": trainer.step,
            "train_s": round(train_s), "cpu_min": round(cpu_s / 60, 1), "matmul_gflops": round(matmul / 1e9, 1),
            "gflop_per_step": round(flops_per_step / 1e9, 2), "critic_images_per_s": round(images_per_s, 1),
            "flops_share": round(share, 3), "minutes_to_pass": state["minutes_to_pass"], "checkpoints": log,
        }, args.record_dir)  # fmt: skip


if __name__ == "__main__":
    main()
