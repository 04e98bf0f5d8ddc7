"""Throughput figures for ``bench/gan.py``: FLOPs of one training step (counted at the dispatcher), a matmul probe.

``torch.utils.flop_counter.FlopCounterMode`` tracks modules with hooks that fail on the double backward of the
gradient penalty, so :func:`count_flops` is a plain dispatch mode using the same per-operator formulas
(convolutions forward and backward, matrix products); element-wise work is not counted, as usual.
"""

from __future__ import annotations

import time
from collections.abc import Callable


def count_flops(fn: Callable[[], object]) -> int:
    """Floating-point operations (multiply-add = 2) of the matmuls and convolutions ``fn()`` runs."""
    from torch.utils._python_dispatch import TorchDispatchMode
    from torch.utils.flop_counter import flop_registry

    class _Counter(TorchDispatchMode):
        total = 0

        def __torch_dispatch__(self, func, types, args=(), kwargs=None):
            kwargs = kwargs or {}
            out = func(*args, **kwargs)
            formula = flop_registry.get(func._overloadpacket)
            if formula is not None:
                _Counter.total += int(formula(*args, **kwargs, out_val=out))
            return out

    with _Counter():
        fn()
    return _Counter.total


def matmul_flops_per_s(n: int = 1024, seconds: float = 2.0) -> float:
    """Measured float32 matrix-multiply rate of this machine (``n x n`` products, current thread count)."""
    import torch

    a, b = torch.randn(n, n), torch.randn(n, n)
    for _ in range(3):
        a @ b
    reps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        a @ b
        reps += 1
    return 2.0 * n**3 * reps / (time.perf_counter() - start)
