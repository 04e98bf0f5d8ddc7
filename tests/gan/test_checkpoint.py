"""Checkpoint files: checksum of the weights, finite weights, one format version, strict configuration keys."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from pavedem.errors import BadInputError
from pavedem.gan.checkpoint import (
    DATA_KEYS,
    WEIGHT_KEYS,
    CheckpointError,
    history_rows,
    read_checkpoint,
    weights_digest,
)
from pavedem.gan.config import TrainConfig
from pavedem.gan.sample import GanModel
from pavedem.gan.trainer import Trainer

torch.set_num_threads(1)


def _edited(src, dst, edit, rehash):
    """``src`` loaded raw, changed by ``edit(ck)``, saved at ``dst`` (with a fresh checksum if ``rehash``)."""
    ck = torch.load(src, map_location="cpu", weights_only=True)
    edit(ck)
    if rehash:
        ck["weights_sha256"] = weights_digest(ck)
    torch.save(ck, dst)
    return dst


def test_corrupt_checkpoint_gives_clear_error(tiny_checkpoints, tmp_path):
    good, _ = tiny_checkpoints
    data = good.read_bytes()
    (tmp_path / "trunc.pt").write_bytes(data[: len(data) // 2])
    (tmp_path / "garbage.pt").write_bytes(b"not a checkpoint at all" * 10)
    torch.save({"weights": torch.zeros(2)}, tmp_path / "other.pt")
    assert read_checkpoint(good)["step"] == 1
    for name, msg in [
        ("trunc.pt", "corrupt"),
        ("garbage.pt", "corrupt"),
        ("other.pt", "not a pavedem GAN"),
        ("missing.pt", "does not exist"),
    ]:
        with pytest.raises(CheckpointError, match=msg) as err:
            read_checkpoint(tmp_path / name)
        assert str(tmp_path / name) in str(err.value) and "\n" not in str(err.value)


def test_every_weight_is_covered_by_the_stored_checksum(tiny_checkpoints, tmp_path):
    good, _ = tiny_checkpoints
    ck = read_checkpoint(good)
    assert ck["weights_sha256"] == weights_digest(ck) and len(ck["weights_sha256"]) == 64
    assert set(WEIGHT_KEYS) <= set(ck)  # the tiny model has an average (ema) too: all three are checked
    for key in WEIGHT_KEYS:
        name = next(n for n, v in ck[key].items() if v.is_floating_point() and v.numel())

        def nudge(c, key=key, name=name):
            c[key][name].view(-1)[0] += 1e-3

        p = _edited(good, tmp_path / f"altered_{key}.pt", nudge, rehash=False)
        with pytest.raises(CheckpointError, match="do not match the checksum"):
            read_checkpoint(p)
        with pytest.raises(CheckpointError, match="do not match the checksum"):
            GanModel.load(p)
        # the same change with its checksum recomputed loads: the check is the checksum, not the values
        assert read_checkpoint(_edited(good, tmp_path / f"rehashed_{key}.pt", nudge, rehash=True))["step"] == 1
    # the checksum depends on every bit of a weight (here one unit in the last place), and on its name
    a = {"generator": {"w": torch.tensor([1.0, 2.0])}}
    b = {"generator": {"w": torch.nextafter(a["generator"]["w"], torch.tensor(3.0))}}
    c = {"generator": {"v": torch.tensor([1.0, 2.0])}}
    assert len({weights_digest(a), weights_digest(b), weights_digest(c)}) == 3


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_weights_are_refused_even_with_a_matching_checksum(tiny_checkpoints, tmp_path, bad):
    good, _ = tiny_checkpoints
    ck = read_checkpoint(good)
    name = next(n for n, v in ck["critic"].items() if v.is_floating_point())

    def poison(c):
        c["critic"][name].view(-1)[-1] = bad

    p = _edited(good, tmp_path / "bad.pt", poison, rehash=True)
    with pytest.raises(CheckpointError, match=f"weight critic.{name} holds NaN or infinite"):
        read_checkpoint(p)


def test_only_the_current_format_version_is_read(tiny_checkpoints, tmp_path):
    good, _ = tiny_checkpoints

    def v1(c):  # the first format: no checksum
        c["version"] = 1
        del c["weights_sha256"]

    with pytest.raises(CheckpointError, match="version 1 is not supported"):
        read_checkpoint(_edited(good, tmp_path / "v1.pt", v1, rehash=False))
    with pytest.raises(CheckpointError, match="lacks \\['weights_sha256'\\]"):
        read_checkpoint(_edited(good, tmp_path / "nosum.pt", lambda c: c.pop("weights_sha256"), rehash=False))
    with pytest.raises(CheckpointError, match="lacks \\['critic'\\]"):
        read_checkpoint(_edited(good, tmp_path / "nocritic.pt", lambda c: c.pop("critic"), rehash=True))
    with pytest.raises(CheckpointError, match="history is damaged"):
        read_checkpoint(_edited(good, tmp_path / "hist.pt", lambda c: c["history"][0].pop(), rehash=False))
    for key in ("blur", "size_law"):
        with pytest.raises(CheckpointError, match=f"data record lacks \\['{key}'\\]"):
            read_checkpoint(_edited(good, tmp_path / "nodata.pt", lambda c, k=key: c["data"].pop(k), rehash=False))
    assert set(DATA_KEYS) <= set(read_checkpoint(good)["data"])


def test_config_keys_are_checked(tiny_checkpoints, tiny_set, tmp_path):
    with pytest.raises(BadInputError) as err:
        TrainConfig.from_dict({"steps": 3, "stpes": 4}, origin="cfg.json")
    msg = str(err.value)
    assert msg.startswith("cfg.json: unknown key 'stpes' (known: model, steps, batch,") and msg.endswith(
        "deterministic)"
    )
    with pytest.raises(BadInputError, match="cfg.json: missing key 'model'"):
        TrainConfig.from_dict({"steps": 3}, origin="cfg.json", complete=True)
    assert TrainConfig.from_dict({"steps": 3}).steps == 3  # partial settings keep the defaults for the rest
    with pytest.raises(BadInputError, match="not a mapping"):
        TrainConfig.from_dict([("steps", 3)])
    good, _ = tiny_checkpoints
    extra = _edited(good, tmp_path / "extra.pt", lambda c: c["config"].__setitem__("old_option", 1), rehash=False)
    with pytest.raises(CheckpointError, match="config: unknown key 'old_option'") as err:
        read_checkpoint(extra)
    assert str(err.value).startswith(str(extra))
    with pytest.raises(CheckpointError, match="config: missing key 'upsample'"):
        read_checkpoint(_edited(good, tmp_path / "lacking.pt", lambda c: c["config"].pop("upsample"), rehash=False))
    with pytest.raises(BadInputError, match="Trainer.resume: unknown key 'setps'"):
        Trainer.resume(good, tiny_set, setps=5)


def test_history_round_trips_through_a_checkpoint(tiny_set, tmp_path):
    t = Trainer(TrainConfig(size=32, dim=8, z_dim=16, batch=8, steps=3, threads=1), tiny_set).run(progress=False)
    rows = history_rows(read_checkpoint(t.save(tmp_path / "c.pt")))
    assert [r["step"] for r in rows] == [1, 2, 3] and all(isinstance(r["step"], int) for r in rows)
    assert rows == t.history
    dc = Trainer(TrainConfig(model="dcgan", size=32, dim=8, z_dim=16, batch=8, steps=1, threads=1), tiny_set)
    dc_rows = history_rows(read_checkpoint(dc.run(progress=False).save(tmp_path / "d.pt")))
    assert "wasserstein" not in dc_rows[0] and np.isfinite(dc_rows[0]["d_loss"])  # figures a model does not log
