"""Networks, losses, augmentation, the training loop and its exact resume, rendering."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from pavedem.gan.checkpoint import CheckpointError
from pavedem.gan.config import TrainConfig, smooth_label
from pavedem.gan.data import build_silhouettes, render_silhouette, split_holdout
from pavedem.gan.models import (
    MODELS,
    Critic,
    Enlarge,
    Generator,
    LossWeights,
    critic_loss,
    generator_loss,
    gradient_penalty,
)
from pavedem.gan.trainer import Trainer

torch.set_num_threads(1)


def test_gradient_penalty_matches_linear_critic():
    torch.manual_seed(0)
    w = torch.randn(1, 3, 5, 5)
    critic = lambda x: (x * w).flatten(1).sum(1) + 0.7  # noqa: E731  gradient = w for every sample
    real, fake = torch.randn(6, 3, 5, 5), torch.randn(6, 3, 5, 5)
    alpha = torch.rand(6, 1, 1, 1)
    expected = (w.norm() - 1.0) ** 2  # norm over all non-batch dims, identical for every sample
    assert torch.allclose(gradient_penalty(critic, real, fake, alpha), expected, rtol=1e-5)
    # a critic with unit-norm gradient has no penalty; alpha must be one weight per sample
    unit = w / w.norm()
    assert gradient_penalty(lambda x: (x * unit).flatten(1).sum(1), real, fake, alpha) < 1e-10
    with pytest.raises(ValueError, match="alpha"):
        gradient_penalty(critic, real, fake, torch.rand(6, 3, 5, 5))


def test_gradient_penalty_is_per_sample_on_a_quadratic_critic():
    # D(x) = 0.5 |x|^2 has gradient x: the penalty is the mean of (|x^_i| - 1)^2 over samples
    real, fake = torch.randn(4, 1, 3, 3), torch.randn(4, 1, 3, 3)
    alpha = torch.rand(4, 1, 1, 1)
    x = alpha * real + (1 - alpha) * fake
    expected = ((x.flatten(1).norm(dim=1) - 1) ** 2).mean()
    got = gradient_penalty(lambda v: 0.5 * (v**2).flatten(1).sum(1), real, fake, alpha)
    assert torch.allclose(got, expected, rtol=1e-5)


@pytest.mark.parametrize("size", [32, 64])
def test_critic_has_no_batch_norm_and_scores_each_sample_alone(size):
    critic = Critic([4, 2], size=size, dim=8)
    assert not any(isinstance(m, torch.nn.modules.batchnorm._BatchNorm) for m in critic.modules())
    assert any(isinstance(m, torch.nn.GroupNorm) for m in critic.modules())
    critic.train()
    x = torch.randn(5, 1, size, size)
    s1, _ = critic(x)
    x2 = x.clone()
    x2[1:] = torch.randn(4, 1, size, size)  # change the other samples of the batch
    s2, _ = critic(x2)
    assert torch.allclose(s1[0], s2[0], atol=1e-6)
    assert not any(isinstance(m, torch.nn.Sigmoid) for m in critic.modules())


@pytest.mark.parametrize("size,upsample", [(32, "deconv"), (64, "deconv"), (32, "nearest"), (64, "bilinear")])
def test_shapes(size, upsample):
    g, d = Generator([4, 2], size=size, dim=8, z_dim=16, upsample=upsample), Critic([4, 2], size=size, dim=8)
    assert any(isinstance(m, Enlarge) for m in g.modules()) == (upsample != "deconv")
    z = torch.randn(3, 16)
    y = [torch.tensor([0, 1, 3]), torch.tensor([1, 0, 1])]
    img = g(z, y)
    assert img.shape == (3, 1, size, size)
    score, logits = d(img)
    assert score.shape == (3,)
    assert [lg.shape for lg in logits] == [(3, 4), (3, 2)]
    with pytest.raises(ValueError, match="power of two"):
        Critic([2], size=48)


@pytest.mark.parametrize("upsample,out_blur", [("deconv", 0.0), ("nearest", 0.0), ("nearest", 0.7)])
def test_generator_output_spans_the_silhouette_range_the_pipeline_reads(upsample, out_blur):
    """The generator's last layer, set to a uniform value b, gives tanh(b) everywhere, and the pipeline reads
    -1 as background and +1 as particle (area, backlit grey level); the particle is what lies above 0."""
    from pavedem.gan.pipeline import quality_reason, silhouette_area_px, to_backlit

    size = 32
    g = Generator([4, 2], size=size, dim=8, z_dim=16, upsample=upsample, out_blur=out_blur).eval()
    last = [m for m in g.net if isinstance(m, (torch.nn.Conv2d, torch.nn.ConvTranspose2d))][-1]
    z, y = torch.randn(2, 16), [torch.tensor([0, 3]), torch.tensor([1, 0])]
    cases = [(-50.0, 0.0, "empty"), (-0.5, (1 + np.tanh(-0.5)) / 2, "empty"), (0.0, 0.5, "empty"),
             (0.5, (1 + np.tanh(0.5)) / 2, "border"), (50.0, 1.0, "border")]  # fmt: skip
    with torch.no_grad():
        last.weight.zero_()
        for b, cover, reason in cases:
            last.bias.fill_(b)
            img = g(z, y)[:, 0].numpy()
            assert img.shape == (2, size, size)
            np.testing.assert_allclose(img, np.tanh(b), atol=1e-6)
            np.testing.assert_allclose(silhouette_area_px(img), cover * size * size, rtol=1e-5)
            np.testing.assert_array_equal(to_backlit(img[0], 1), np.round((1 - cover) * 255))
            assert quality_reason(img[0]) == reason  # nothing above 0: empty; all above 0: touches the edge
    assert img.min() == img.max() == 1.0  # saturates at the particle's value: the whole range is reached


def test_output_blur_is_a_fixed_normalised_gaussian_and_keeps_the_weights_layout():
    from pavedem.gan.models import GaussianBlur

    b = GaussianBlur(1.0)
    img = torch.zeros(1, 1, 15, 15)
    img[0, 0, 7, 7] = 1.0
    out = b(img)
    assert float(out.sum()) == pytest.approx(1.0, abs=1e-6)  # mass kept (edges replicated, far from the border)
    assert torch.allclose(out[0, 0], out[0, 0].T, atol=1e-7) and float(out.max()) == pytest.approx(
        1 / (2 * np.pi), rel=0.02
    )
    assert not list(b.parameters())  # fixed, not trained
    g0 = Generator([4, 2], size=32, dim=8, z_dim=16, upsample="nearest")
    g1 = Generator([4, 2], size=32, dim=8, z_dim=16, upsample="nearest", out_blur=0.7)
    assert g0.state_dict().keys() == g1.state_dict().keys()  # checkpoints load either way
    g1.load_state_dict(g0.state_dict())
    z, y = torch.randn(2, 16), [torch.tensor([0, 3]), torch.tensor([1, 0])]
    assert g1(z, y).shape == (2, 1, 32, 32) and not torch.allclose(g0(z, y), g1(z, y))
    with pytest.raises(ValueError, match="out_blur"):
        GaussianBlur(0.0)


def test_bilinear_for_one_label_value_enlarges_those_samples_bilinearly():
    torch.manual_seed(0)
    g = Generator([4, 2], size=32, dim=8, z_dim=16, upsample="nearest", smooth_label=(1, 1)).eval()
    near = Generator([4, 2], size=32, dim=8, z_dim=16, upsample="nearest").eval()
    bil = Generator([4, 2], size=32, dim=8, z_dim=16, upsample="bilinear").eval()
    near.load_state_dict(g.state_dict())  # same weights layout, so checkpoints load either way
    bil.load_state_dict(g.state_dict())
    z, y = torch.randn(4, 16), [torch.tensor([0, 1, 2, 3]), torch.tensor([0, 1, 1, 0])]
    with torch.no_grad():
        out, a, b = g(z, y), near(z, y), bil(z, y)
    flagged = y[1] == 1
    assert torch.equal(out[flagged], b[flagged]) and torch.equal(out[~flagged], a[~flagged])
    assert not torch.allclose(a[flagged], b[flagged])  # the two enlargements really differ
    x, mask = torch.randn(3, 2, 4, 4), torch.tensor([True, False, True])
    near_x, bil_x = (torch.nn.functional.interpolate(x, scale_factor=2, mode=m) for m in ("nearest", "bilinear"))
    half = Enlarge("nearest", 0.5)(x, mask)  # the default blend of TrainConfig
    assert torch.allclose(half[mask], 0.5 * (near_x + bil_x)[mask], atol=1e-6) and torch.equal(
        half[~mask], near_x[~mask]
    )
    with pytest.raises(ValueError, match="bilinear_weight"):
        Generator([4, 2], size=32, upsample="nearest", smooth_label=(1, 1), bilinear_weight=1.5)
    with pytest.raises(ValueError, match="smooth_label"):
        Generator([4, 2], size=32, upsample="deconv", smooth_label=(1, 1))
    with pytest.raises(ValueError, match="smooth_label"):
        Generator([4, 2], size=32, upsample="nearest", smooth_label=(1, 2))


def test_the_default_config_blends_bilinear_into_the_after_abrasion_samples_only(tiny_set):
    """What the defaults (upsample, bilinear_for, bilinear_weight) do to the generator a training builds: samples
    labelled abrasion=after are enlarged by a blend that is neither the plain enlargement nor pure bilinear,
    the others by the plain enlargement."""
    cfg = TrainConfig(size=32, dim=8, z_dim=16, batch=8, threads=1)
    g = Trainer(cfg, tiny_set).G.eval().to(memory_format=torch.contiguous_format)  # as the two below
    names = list(tiny_set.vocab)
    k, after = names.index("abrasion"), tiny_set.vocab["abrasion"].index("after")
    n_classes = [len(tiny_set.vocab[n]) for n in names]
    plain = Generator(n_classes, 32, 8, 16, cfg.emb_dim, cfg.upsample, cfg.out_blur).eval()
    bilinear = Generator(n_classes, 32, 8, 16, cfg.emb_dim, cfg.upsample, cfg.out_blur, (k, after), 1.0).eval()
    plain.load_state_dict(g.state_dict())
    bilinear.load_state_dict(g.state_dict())
    codes = torch.tensor([after, 1 - after, after, 1 - after])
    y = [codes if i == k else torch.zeros(4, dtype=torch.long) for i in range(len(names))]
    z = torch.randn(4, 16)
    with torch.no_grad():
        out, a, b = g(z, y), plain(z, y), bilinear(z, y)
    is_after = codes == after
    assert torch.equal(out[~is_after], a[~is_after])
    assert not torch.allclose(out[is_after], a[is_after], atol=1e-4)
    assert not torch.allclose(out[is_after], b[is_after], atol=1e-4)


def test_bilinear_for_rule_resolution():
    vocab = {"size_class": ["2-5.6", "5.6-8"], "abrasion": ["before", "after"]}
    assert smooth_label(TrainConfig(), vocab) == (1, 1)
    assert smooth_label(TrainConfig(), {"size_class": ["2-5.6"]}) is None  # no abrasion label: unused
    assert smooth_label(TrainConfig(), {}) is None  # unconditional model
    assert smooth_label(TrainConfig(bilinear_for=""), vocab) is None
    with pytest.raises(ValueError, match="label=value"):
        smooth_label(TrainConfig(bilinear_for="abrasion"), vocab)
    with pytest.raises(ValueError, match="bilinear-for ''"):
        smooth_label(TrainConfig(upsample="deconv"), vocab)


@pytest.mark.parametrize("model", sorted(MODELS))
def test_losses_finite_for_every_model(model, tiny_set):
    t = Trainer(TrainConfig(model=model, size=32, dim=8, z_dim=16, batch=8, steps=3, seed=1), tiny_set)
    t.run(progress=False)
    assert len(t.history) == 3
    for row in t.history:
        assert np.isfinite([row["d_loss"], row["g_loss"]]).all()
        assert ("wasserstein" in row) == MODELS[model][1]
        assert ("ce_real" in row) == MODELS[model][0]
    assert t.cfg.n_critic == (5 if MODELS[model][1] else 1)


def test_loss_formulas_acwgan():
    torch.manual_seed(0)
    critic = Critic([3], size=8, dim=4)
    real, fake = torch.randn(4, 1, 8, 8), torch.randn(4, 1, 8, 8)
    y = [torch.tensor([0, 1, 2, 1])]
    alpha = torch.rand(4, 1, 1, 1)
    w = LossWeights(gp=10.0, ac_d=1.0, ac_g=0.1)
    loss, logs = critic_loss("acwgan-gp", critic, real, fake, y, y, alpha, w)
    s_r, lg_r = critic(real)
    s_f, _ = critic(fake)
    ce = torch.nn.functional.cross_entropy(lg_r[0], y[0])
    expected = s_f.mean() - s_r.mean() + 10 * gradient_penalty(critic, real, fake, alpha) + ce
    assert torch.allclose(loss, expected, rtol=1e-5)
    g_loss, _ = generator_loss("acwgan-gp", critic, fake, y, w)
    _, lg_f = critic(fake)
    assert torch.allclose(g_loss, -s_f.mean() + 0.1 * torch.nn.functional.cross_entropy(lg_f[0], y[0]), rtol=1e-5)


def _state(t):
    return {**{f"G.{k}": v for k, v in t.G.state_dict().items()}, **{f"D.{k}": v for k, v in t.D.state_dict().items()}}


@pytest.mark.parametrize("threads", [1, 2])
def test_resume_reproduces_uninterrupted_run_bitwise(tiny_set, tmp_path, threads):
    cfg = TrainConfig(size=32, dim=8, z_dim=16, batch=8, steps=6, checkpoint_every=3, seed=3, threads=threads)
    full = Trainer(cfg, tiny_set).run(progress=False)
    part = Trainer(cfg, tiny_set).run(until=3, out_dir=tmp_path, progress=False)
    ck = tmp_path / "checkpoints" / "step_000003.pt"
    assert ck.is_file() and (tmp_path / "losses.csv").is_file()
    del part
    resumed = Trainer.resume(ck, tiny_set).run(progress=False)
    assert resumed.step == full.step == 6
    a, b = _state(full), _state(resumed)
    assert a.keys() == b.keys()
    for k in a:
        assert torch.equal(a[k], b[k]), k
    for ra, rb in zip(full.history, resumed.history, strict=True):
        assert ra["d_loss"] == rb["d_loss"] and ra["g_loss"] == rb["g_loss"]
    # the optimiser moments continue too
    sa, sb = full.opt_d.state_dict()["state"], resumed.opt_d.state_dict()["state"]
    assert all(torch.equal(sa[i]["exp_avg_sq"], sb[i]["exp_avg_sq"]) for i in sa)
    # different seeds really differ (the comparison above can fail)
    other = Trainer(TrainConfig(**{**cfg.__dict__, "seed": 4}), tiny_set).run(progress=False)
    assert not torch.equal(_state(other)["G.fc.weight"], a["G.fc.weight"])
    torch.set_num_threads(1)


def test_learning_rate_decays_linearly_to_zero(tiny_set):
    cfg = TrainConfig(size=32, dim=8, z_dim=16, batch=8, steps=4, seed=1, lr=1e-3, lr_decay=True)
    t = Trainer(cfg, tiny_set)
    seen = []
    for _ in range(4):
        t.train_step()
        seen.append([g["lr"] for opt in (t.opt_d, t.opt_g) for g in opt.param_groups])
    assert np.allclose(seen, [[1e-3 * f] * 2 for f in (1.0, 0.75, 0.5, 0.25)])
    flat = Trainer(TrainConfig(**{**cfg.__dict__, "lr_decay": False}), tiny_set).run(progress=False)
    assert all(g["lr"] == 1e-3 for g in flat.opt_g.param_groups)


def test_resume_refuses_other_data(tiny_set, tmp_path):
    t = Trainer(TrainConfig(size=32, dim=8, z_dim=16, batch=8, steps=1), tiny_set).run(progress=False)
    p = t.save(tmp_path / "c.pt")
    with pytest.raises(CheckpointError, match="different data"):
        Trainer.resume(p, tiny_set.subset(np.arange(10)))


def test_render_centres_and_keeps_size_within_a_class():
    t = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    circle = lambda r, cx=0.0: np.stack([cx + r * np.cos(t), 5 + r * np.sin(t)], 1)  # noqa: E731
    img = render_silhouette(circle(2.0, cx=40.0), mm_per_px=0.1, size=64)
    cover = (img + 1) / 2
    assert abs(cover.sum() * 0.01 - np.pi * 4) / (np.pi * 4) < 0.01  # area in mm^2 within 1 %
    rows, cols = np.indices(cover.shape) + 0.5
    assert abs((cover * rows).sum() / cover.sum() - 32) < 0.05 and abs((cover * cols).sum() / cover.sum() - 32) < 0.05
    s = build_silhouettes(
        [circle(1.0), circle(2.0), circle(6.0)], {"size_class": ["a", "a", "b"]}, size=32, max_size_ratio=None
    )
    assert s.scale["a"] == pytest.approx(2 * 2.0 * 1.08 / 32, rel=1e-3)
    area = ((s.images + 1) / 2).sum(axis=(1, 2))
    assert area[1] / area[0] == pytest.approx(4.0, rel=0.05)  # size within class a survives
    assert area[2] == pytest.approx(area[1], rel=0.05)  # each class fills its own canvas alike


def test_size_range_cap_draws_small_grains_larger_and_reads_them_back():
    from pavedem.gan.data import pixel_size_of

    t = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    circle = lambda r: np.stack([r * np.cos(t), r * np.sin(t)], 1)  # noqa: E731
    radii = [1.0, 2.0, 4.0, 5.0, 6.0]
    s = build_silhouettes(
        [circle(r) for r in radii], {"size_class": ["a", "a", "a", "b", "b"]}, size=64, max_size_ratio=2.0
    )
    assert s.size_law["a"]["gamma"] == pytest.approx(0.5, rel=1e-3) and "b" not in s.size_law  # b spans 1.2x only
    area = ((s.images + 1) / 2).sum(axis=(1, 2))
    assert area[0] < area[1] < area[2] and area[2] / area[0] == pytest.approx(4.0, rel=0.03)  # radius range 4 -> 2
    assert area[4] / area[3] == pytest.approx(1.44, rel=0.03)  # within the cap: one pixel size, as before
    assert (s.images[:, [0, -1], :] < -0.999).all() and (s.images[:, :, [0, -1]] < -0.999).all()  # all fit
    for i, g in enumerate(["a", "a", "a", "b", "b"]):
        mmpp = pixel_size_of(area[i], s.scale[g], s.size_law.get(g))
        assert mmpp == pytest.approx(s.mm_per_px[i], rel=0.01)  # read back from the image alone
        assert area[i] * mmpp**2 == pytest.approx(np.pi * radii[i] ** 2, rel=0.02)  # the true size in mm^2
    flat = build_silhouettes([circle(r) for r in radii[:3]], {"size_class": ["a"] * 3}, size=64, max_size_ratio=None)
    assert flat.size_law == {} and len(set(flat.mm_per_px)) == 1
    with pytest.raises(ValueError, match="max_size_ratio"):
        build_silhouettes([circle(1.0), circle(3.0)], {"size_class": ["a", "a"]}, max_size_ratio=1.0)


def test_blurred_render_keeps_area_and_centre_and_is_recorded():
    t = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    sq = np.array([[-2.0, -2.0], [2.0, -2.0], [2.0, 2.0], [-2.0, 2.0]])
    sharp = render_silhouette(sq, mm_per_px=0.1, size=64)
    soft = render_silhouette(sq, mm_per_px=0.1, size=64, blur=1.0)
    cover = lambda img: (img + 1) / 2  # noqa: E731
    assert cover(soft).sum() == pytest.approx(cover(sharp).sum(), rel=1e-3)  # the blur moves area, never loses it
    # the edge is wider: more partly covered pixels, and the straight edges stay where they were (cover 0.5)
    partial = lambda img: ((cover(img) > 0.02) & (cover(img) < 0.98)).sum()  # noqa: E731
    assert partial(soft) > 2 * partial(sharp)
    row = cover(soft)[32]
    assert row[11] < 0.5 < row[12] and row[51] > 0.5 > row[52]
    with pytest.raises(ValueError, match="blur"):
        render_silhouette(sq, mm_per_px=0.1, blur=-1.0)
    s = build_silhouettes([sq, 2 * np.stack([np.cos(t), np.sin(t)], 1)], {"size_class": ["a", "a"]}, size=32, blur=0.8)
    assert s.meta["blur"] == 0.8


def test_holdout_is_stratified(tiny_set):
    tr, ho = split_holdout(tiny_set, 0.25, seed=0)
    assert len(np.intersect1d(tr, ho)) == 0 and len(tr) + len(ho) == len(tiny_set)
    codes = tiny_set.class_codes()
    assert all((codes[ho] == c).sum() == 4 for c in range(4))


def test_the_package_imports_without_torch():
    import subprocess
    import sys

    # every module but the networks (and the CLI's help) loads without torch; importing one of torch's modules is
    # what the assert would catch
    mods = "cli, config, augment, checkpoint, trainer, plots, train, sample, validate, classifier, data, pipeline"
    code = (
        f"import sys, pavedem.gan; from pavedem.gan import {mods}; from pavedem.gan import TrainConfig, Trainer; "
        "assert 'torch' not in sys.modules, 'torch imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
    check = "import sys, pavedem.gan.models; assert 'torch' in sys.modules"  # the check can fail
    subprocess.run([sys.executable, "-c", check], check=True)


def test_projection_critic_shapes_and_label_dependence():
    torch.manual_seed(0)
    critic = Critic([4, 2], size=32, dim=8, projection=True)
    x = torch.randn(5, 1, 32, 32)
    y = [torch.tensor([0, 1, 2, 3, 0]), torch.tensor([0, 1, 0, 1, 1])]
    s, logits = critic(x, y)
    assert s.shape == (5,) and [lg.shape for lg in logits] == [(5, 4), (5, 2)]
    # the score is psi(h) + sum_k <V_k[y_k], h>
    h = critic.features(x)
    want = critic.score(h).squeeze(1) + sum((e.weight[yk] * h).sum(1) for e, yk in zip(critic.proj, y, strict=True))
    assert torch.allclose(s, want, atol=1e-5)
    s2, _ = critic(x, [y[0], 1 - y[1]])
    assert not torch.allclose(s, s2)
    with pytest.raises(ValueError, match="projection"):
        critic(x)
    # losses run and are finite with labels threaded through, penalty included
    w = LossWeights()
    loss, logs = critic_loss("acwgan-gp", critic, x, torch.randn_like(x), y, y, torch.rand(5, 1, 1, 1), w)
    g_loss, _ = generator_loss("acwgan-gp", critic, torch.randn_like(x), y, w)
    assert torch.isfinite(loss) and torch.isfinite(g_loss) and np.isfinite(logs["gp"])
    # the penalty sees the labels: it equals the one computed by hand with them
    alpha = torch.rand(5, 1, 1, 1)
    fake = torch.randn_like(x)
    xh = (alpha * x + (1 - alpha) * fake).requires_grad_(True)
    (g,) = torch.autograd.grad(critic(xh, y)[0].sum(), xh)
    assert torch.allclose(
        gradient_penalty(critic, x, fake, alpha, y), ((g.flatten(1).norm(dim=1) - 1) ** 2).mean(), rtol=1e-5
    )


def test_projection_training_steps(tiny_set):
    t = Trainer(TrainConfig(size=32, dim=8, z_dim=16, batch=8, steps=2, seed=1, projection=True), tiny_set).run(
        progress=False
    )
    assert t.D.projection and all(np.isfinite(r["d_loss"]) for r in t.history)
    # unconditional models get no projection (nothing to project)
    u = Trainer(TrainConfig(model="wgan-gp", size=32, dim=8, z_dim=16, batch=8, steps=1, projection=True), tiny_set)
    assert not u.D.projection


def test_ema_is_the_running_average_and_resumes_bitwise(tiny_set, tmp_path):
    from pavedem.gan.sample import GanModel

    cfg = TrainConfig(size=32, dim=8, z_dim=16, batch=8, steps=6, checkpoint_every=3, seed=3, threads=1, ema=0.9)
    t = Trainer(cfg, tiny_set)
    t.train_step()
    e0 = {k: v.clone() for k, v in t.G_ema.state_dict().items()}
    t.train_step()  # the second update (step counter 2): d = min(0.9, (1 + 2) / (10 + 2))
    d = 3.0 / 12.0
    g, e = t.G.state_dict(), t.G_ema.state_dict()
    for k in ("fc.weight", "bn0.running_mean"):
        assert torch.allclose(e[k], d * e0[k] + (1 - d) * g[k], atol=1e-6), k
    assert not torch.equal(e["fc.weight"], g["fc.weight"])
    full = Trainer(cfg, tiny_set).run(progress=False)
    Trainer(cfg, tiny_set).run(until=3, out_dir=tmp_path, progress=False)
    ck = tmp_path / "checkpoints" / "step_000003.pt"
    resumed = Trainer.resume(ck, tiny_set).run(progress=False)
    a, b = full.G_ema.state_dict(), resumed.G_ema.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert all(torch.equal(v, resumed.G.state_dict()[k]) for k, v in full.G.state_dict().items())
    # sampling uses the average by default, the trained weights on request
    p = full.save(tmp_path / "m.pt")
    m_ema, m_raw = GanModel.load(p), GanModel.load(p, ema=False)
    assert torch.equal(m_ema.generator.state_dict()["fc.weight"], a["fc.weight"])
    assert torch.equal(m_raw.generator.state_dict()["fc.weight"], full.G.state_dict()["fc.weight"])
    # a checkpoint without an average cannot resume a run with one
    plain = (
        Trainer(TrainConfig(**{**cfg.__dict__, "ema": 0.0}), tiny_set)
        .run(until=1, progress=False)
        .save(tmp_path / "p.pt")
    )
    with pytest.raises(CheckpointError, match="ema"):
        Trainer.resume(plain, tiny_set, ema=0.9)


def _disc(r, size=64, wobble=0.0, lobes=8):
    yy, xx = np.mgrid[0:size, 0:size] + 0.5
    d, th = np.hypot(xx - size / 2, yy - size / 2), np.arctan2(yy - size / 2, xx - size / 2)
    img = np.clip(r * (1 + wobble * np.sin(lobes * th)) - d + 0.5, 0, 1) * 2 - 1
    return torch.tensor(img, dtype=torch.float32)[None, None]


def test_edge_roughness_is_the_mean_outline_curvature():
    from pavedem.gan.models import EdgeRoughness

    er = EdgeRoughness()
    for r in (8.0, 12.0, 16.0):  # a circle's curvature is 1/r everywhere
        assert float(er(_disc(r))) * r == pytest.approx(1.0, abs=0.1), r
    # a lobed outline of the same size is rougher, and the figure is per image
    both = er(torch.cat([_disc(12.0), _disc(12.0, wobble=0.15)]))
    assert both.shape == (2,) and float(both[1]) > 2 * float(both[0])
    x = _disc(12.0, wobble=0.1).requires_grad_(True)
    (g,) = torch.autograd.grad(er(x).sum(), x)
    assert torch.isfinite(g).all() and float(g.abs().max()) > 0


def test_roughness_matching_is_zero_on_target_and_bounded_away_from_it():
    from pavedem.gan.models import roughness_matching

    mean, sd = torch.tensor([0.08, 0.06]), torch.tensor([0.01, 0.01])
    group = torch.tensor([0, 0, 1, 1])
    on = roughness_matching(torch.tensor([0.07, 0.09, 0.05, 0.07]), group, mean, sd)  # class means on target
    assert float(on) == pytest.approx(0.0, abs=1e-9)
    near = roughness_matching(torch.tensor([0.085, 0.085, 0.06, 0.06]), group, mean, sd)  # z = 0.5 in class 0
    assert float(near) == pytest.approx(0.5 * 0.5**2 / 2, rel=1e-5)
    far = torch.tensor([0.38, 0.38, 0.06, 0.06], requires_grad=True)  # z = 30: the Huber branch
    loss = roughness_matching(far, group, mean, sd)
    assert float(loss.detach()) == pytest.approx(0.5 * 29.5, rel=1e-5)
    (g,) = torch.autograd.grad(loss, far)
    assert torch.allclose(g[:2], torch.full((2,), 0.5 / 2 / 0.01))  # the pull stays 1/sd per class


def test_roughness_matching_trains_and_resumes_bitwise(tiny_set, tmp_path):
    cfg = TrainConfig(
        size=32, dim=8, z_dim=16, batch=8, steps=4, checkpoint_every=2, seed=3, threads=1, rough_weight=1.0
    )
    full = Trainer(cfg, tiny_set).run(progress=False)
    assert full.rough_mean.shape == (4,) and bool((full.rough_sd > 0).all())
    # the fixture's "before" outlines carry a rough edge, the "after" ones none: the targets tell them apart
    vocab = full.data.vocab
    assert list(vocab) == ["size_class", "abrasion"]  # joint class = size class x abrasion, abrasion fastest
    per_class = full.rough_mean.view(len(vocab["size_class"]), 2)
    before, after = vocab["abrasion"].index("before"), vocab["abrasion"].index("after")
    assert bool((per_class[:, before] > per_class[:, after]).all()), per_class
    assert all(np.isfinite(r["rough"]) and r["rough"] > 0 for r in full.history)
    Trainer(cfg, tiny_set).run(until=2, out_dir=tmp_path, progress=False)
    resumed = Trainer.resume(tmp_path / "checkpoints" / "step_000002.pt", tiny_set).run(progress=False)
    assert all(torch.equal(v, resumed.G.state_dict()[k]) for k, v in full.G.state_dict().items())
    assert [r["rough"] for r in full.history] == [r["rough"] for r in resumed.history]
    # an unconditional model matches one pooled target
    u = Trainer(TrainConfig(model="wgan-gp", size=32, dim=8, z_dim=16, batch=8, steps=1, rough_weight=1.0), tiny_set)
    assert u.rough_mean.shape == (1,) and np.isfinite(u.train_step()["rough"])
    with pytest.raises(ValueError, match="rough_weight"):
        Trainer(TrainConfig(size=32, dim=8, z_dim=16, batch=8, rough_weight=-1.0), tiny_set)
