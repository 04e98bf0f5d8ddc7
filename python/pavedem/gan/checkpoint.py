"""GAN checkpoint files: what they hold, how they are written and how they are checked when read.

A checkpoint is a ``torch.save`` dict (read back with ``weights_only=True``, so no code is unpickled):

========================  ===========================================================================
key                       content
========================  ===========================================================================
``format``, ``version``   ``"pavedem-gan-checkpoint"``, :data:`CHECKPOINT_VERSION`
``config``                every setting of :class:`pavedem.gan.config.TrainConfig` (resolved)
``step``                  generator steps done
``generator``, ``critic`` network weights (``state_dict``); ``generator_ema`` too when ``ema > 0``
``opt_g``, ``opt_d``      Adam states
``rng``                   state of the run's ``torch.Generator``
``history``               one row of :data:`LOG_FIELDS` per step (NaN where a model logs no such figure)
``data``                  the training data's record (:data:`DATA_KEYS`: vocabulary, pixel sizes, size
                          laws, rendering, fingerprint, holdout)
``weights_sha256``        :func:`weights_digest` of the weights
========================  ===========================================================================

:func:`write_checkpoint` stores the checksum and writes the file atomically; :func:`read_checkpoint` refuses a
file that is missing, unreadable, of another format or version, incomplete, whose weights are not finite or do
not match their checksum, each with a :class:`CheckpointError` that says so in one line.
"""

from __future__ import annotations

import hashlib
import io
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from pavedem.errors import BadInputError

__all__ = [
    "CHECKPOINT_FORMAT", "CHECKPOINT_VERSION", "DATA_KEYS", "LOG_FIELDS", "WEIGHT_KEYS", "CheckpointError",
    "history_rows", "history_table", "read_checkpoint", "weights_digest", "write_checkpoint",
]  # fmt: skip

CHECKPOINT_FORMAT = "pavedem-gan-checkpoint"
CHECKPOINT_VERSION = 2
#: the network weights a checkpoint's checksum covers (those present)
WEIGHT_KEYS = ("generator", "generator_ema", "critic")
#: the figures logged per step, in the order of a checkpoint's ``history`` rows and of ``losses.csv``
LOG_FIELDS = ("step", "d_loss", "g_loss", "wasserstein", "gp", "ce_real", "acc_real", "ce_fake", "seconds", "rough")
#: what a checkpoint's ``data`` record holds (besides the holdout and provenance of a ``training_set``)
DATA_KEYS = ("area_px_range", "vocab", "scale", "size_law", "scale_by", "size", "fingerprint", "n_train", "blur",
             "max_size_ratio")  # fmt: skip
_TOP_KEYS = ("config", "step", "generator", "critic", "opt_g", "opt_d", "rng", "history", "data", "weights_sha256")


class CheckpointError(BadInputError):
    """A checkpoint file that cannot be used (missing, truncated, corrupt, altered or not a pavedem GAN checkpoint)."""


def weights_digest(ck: Mapping[str, Any]) -> str:
    """SHA-256 of a checkpoint's network weights: every tensor of :data:`WEIGHT_KEYS` (name, dtype, shape and
    bytes, in name order). Stored as ``weights_sha256`` and checked by :func:`read_checkpoint`."""
    import torch

    h = hashlib.sha256()
    for key in WEIGHT_KEYS:
        sd = ck.get(key)
        if sd is None:
            continue
        h.update(f"[{key}]".encode())
        for name in sorted(sd):
            t = sd[name].detach().cpu().contiguous()
            h.update(f"{name}|{t.dtype}|{tuple(t.shape)}|".encode())
            h.update(t.view(-1).view(torch.uint8).numpy().tobytes() if t.numel() else b"")
    return h.hexdigest()


def write_checkpoint(ck: dict[str, Any], path: Path) -> Path:
    """Store ``ck`` with its ``weights_sha256`` at ``path``, atomically (a crash mid-write never leaves a truncated
    file under ``path``). ``ck`` gains the ``weights_sha256`` key."""
    import torch

    from pavedem.atomic import atomic_write_bytes

    ck["weights_sha256"] = weights_digest(ck)
    buf = io.BytesIO()
    torch.save(ck, buf)
    atomic_write_bytes(Path(path), buf.getvalue())
    return Path(path)


def _check_weights(ck: Mapping[str, Any], path: Path) -> None:
    """Every weight is a tensor, every floating one finite, and the checksum matches; else :class:`CheckpointError`."""
    import torch

    for key in WEIGHT_KEYS:
        sd = ck.get(key)
        if sd is None:
            continue
        if not isinstance(sd, dict) or not all(isinstance(v, torch.Tensor) for v in sd.values()):
            raise CheckpointError(f"{key!r} is not a set of weight tensors; the file is damaged", path)
        for name, t in sd.items():
            if t.is_floating_point() and not bool(torch.isfinite(t).all()):
                raise CheckpointError(
                    f"weight {key}.{name} holds NaN or infinite values", path,
                    "the checkpoint is unusable (a diverged training or a damaged file): use an earlier one or retrain",
                )  # fmt: skip
    if ck["weights_sha256"] != weights_digest(ck):
        raise CheckpointError(
            "the weights do not match the checksum stored in the checkpoint (altered or damaged after it was "
            "written)", path, "use another copy or retrain",
        )  # fmt: skip


def read_checkpoint(path: Path) -> dict[str, Any]:
    """Load and check a checkpoint (see the module notes); any problem raises :class:`CheckpointError`."""
    import torch

    from pavedem.gan.config import TrainConfig

    path = Path(path)
    if not path.is_file():
        raise CheckpointError("checkpoint does not exist", path, "give the model.pt of a `pavedem gan train` run")
    try:
        ck = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001  truncated zip, garbage bytes, pickle errors...
        first = str(exc).splitlines()[0][:200] if str(exc) else ""
        raise CheckpointError(
            f"checkpoint cannot be read ({type(exc).__name__}: {first})", path,
            "the file is corrupt or not a pavedem GAN checkpoint",
        ) from None  # fmt: skip
    if not isinstance(ck, dict) or ck.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError("is not a pavedem GAN checkpoint", path, "give the model.pt of a `pavedem gan train` run")
    if ck.get("version") != CHECKPOINT_VERSION:
        raise CheckpointError(
            f"checkpoint version {ck.get('version')!r} is not supported (this pavedem reads {CHECKPOINT_VERSION})",
            path, "retrain with this version of pavedem",
        )  # fmt: skip
    missing = [k for k in _TOP_KEYS if k not in ck]
    if missing:
        raise CheckpointError(f"checkpoint lacks {missing}; the file is damaged", path)
    if not isinstance(ck["config"], dict) or not isinstance(ck["data"], dict):
        raise CheckpointError("the checkpoint's config or data record is damaged", path)
    history = ck["history"]
    if not isinstance(history, list) or not all(isinstance(r, list) and len(r) == len(LOG_FIELDS) for r in history):
        raise CheckpointError(f"the checkpoint's history is damaged (rows of {len(LOG_FIELDS)} figures expected)", path)
    lacking = [k for k in DATA_KEYS if k not in ck["data"]]
    if lacking:
        raise CheckpointError(f"the checkpoint's data record lacks {lacking}; the file is damaged", path)
    try:
        TrainConfig.from_dict(ck["config"], origin=path, complete=True)
    except BadInputError as exc:
        raise CheckpointError(f"config: {exc.problem}", path) from None
    _check_weights(ck, path)
    return ck


def history_table(history: Sequence[Mapping[str, float]]) -> list[list[float]]:
    """Log rows (dicts) as a checkpoint stores them: one list of :data:`LOG_FIELDS` per step, NaN for absent ones."""
    return [[r.get(k, math.nan) for k in LOG_FIELDS] for r in history]


def history_rows(ck: Mapping[str, Any]) -> list[dict[str, float]]:
    """A checkpoint's ``history`` as one dict per step (figures the model does not log left out; ``step`` an int)."""
    rows = []
    for row in ck["history"]:
        r = {k: v for k, v in zip(LOG_FIELDS, row, strict=True) if not (isinstance(v, float) and math.isnan(v))}
        r["step"] = int(r["step"])
        rows.append(r)
    return rows
