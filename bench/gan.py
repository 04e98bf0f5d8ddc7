"""Benchmark of GAN training: throughput, share of the machine's matmul FLOP/s, wall time to pass the marks.

    PYTHONPATH=python python bench/gan.py [--source DB_OR_ANALYSIS] [--threads 2] [--max-minutes 20]

Prints one line::

    critic_images_per_s=... flops_share=... minutes_to_pass=...

* ``critic_images_per_s``: real images through the critic per second of training (each critic step also
  scores as many fakes and interpolates, see :mod:`pavedem.gan.train`);
* ``flops_share``: FLOPs of one training step (matmuls and convolutions, counted at the dispatcher by
  :func:`pavedem.gan.perf.count_flops`) times steps per second, over the FLOP/s of a 1024 x 1024 float32
  matmul measured with the same thread count;
* ``minutes_to_pass``: training wall time (validation excluded) to the first checkpoint whose validation passes
  the marks of :mod:`pavedem.gan.validate`; ``inf`` when none passes within ``--max-minutes``.

Without ``--source`` the labelled sample set is generated and analysed first (``pavedem samples generate``).
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--source", type=Path, help="database file or analysis folder (default: the generated sample set)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--max-minutes", type=float, default=20.0)
    ap.add_argument("--validate-every", type=int, default=250, help="generator steps between validations")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--config", type=str, default="{}", help="JSON overrides of TrainConfig (e.g. '{\"dim\": 32}')")
    args = ap.parse_args()

    import torch

    from pavedem.gan.data import training_set
    from pavedem.gan.perf import count_flops, matmul_flops_per_s
    from pavedem.gan.train import Trainer, TrainConfig
    from pavedem.gan.validate import validate

    torch.set_num_threads(args.threads)
    out = args.out or Path(tempfile.mkdtemp(prefix="pavedem_bench_gan_"))
    source = args.source
    if source is None:
        from pavedem.imaging.analyze import run_analysis
        from pavedem.imaging.samples import generate_samples

        generate_samples(out / "samples", seed=args.seed)
        run_analysis(out / "samples", out / "analysis", overlays=False, progress=False)
        source = out / "analysis"

    data, train, hold = training_set(source)  # the default split (split seed 0), as `pavedem gan train`
    tdata = data.subset(train)
    cfg = TrainConfig(seed=args.seed, threads=args.threads, **json.loads(args.config))
    probe = Trainer(cfg, tdata)
    probe.train_step()  # warm-up
    flops_per_step = count_flops(probe.train_step)
    matmul = matmul_flops_per_s()
    del probe
    print(f"# threads={args.threads} matmul_gflops={matmul / 1e9:.1f} gflop_per_step={flops_per_step / 1e9:.2f}", flush=True)

    trainer = Trainer(cfg, tdata)
    train_s, minutes_to_pass, log = 0.0, math.inf, []
    while train_s < args.max_minutes * 60 and trainer.step < 100_000:
        t0 = time.perf_counter()
        trainer.run(until=trainer.step + args.validate_every, progress=False)
        train_s += time.perf_counter() - t0
        ck = trainer.save(out / "checkpoints" / f"step_{trainer.step:06d}.pt")
        rep = validate([ck], source, out / f"validation_{trainer.step:06d}", n_per_class=100, seed=args.seed, tsne=False)
        p = rep["pass"]
        ks = rep["models"][cfg.model]["per_class"]
        worst = max(v["ga"]["ks"] / (2 * v["ga"]["ks_ref"]) for v in ks.values())
        log.append({"step": trainer.step, "train_min": train_s / 60, "passed": p["passed"],
                    "classifier_ratio": p["classifier_ratio"], "ga_ks_worst_ratio": worst,
                    "abrasion_ok": p["abrasion_effect_ok"]})  # fmt: skip
        print(json.dumps(log[-1]), flush=True)
        if p["passed"]:
            minutes_to_pass = train_s / 60
            break
    steps_per_s = trainer.step / train_s
    images_per_s = steps_per_s * trainer.cfg.n_critic * trainer.cfg.batch
    share = flops_per_step * steps_per_s / matmul
    print(f"# steps={trainer.step} train_s={train_s:.0f} out={out}")
    print(f"critic_images_per_s={images_per_s:.1f} flops_share={share:.3f} minutes_to_pass={minutes_to_pass:.2f}")


if __name__ == "__main__":
    main()
