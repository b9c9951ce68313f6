"""Memory bounds for temporal operators over long windows.

The smooth semantics (``sound``, ``lse``) aggregate each window of ``F[a,b]`` / ``G[a,b]`` with
tensors of shape ``(B, n, b-a+1)`` (``n`` time steps), and Until's prefixes add another axis
under ``sound``: ``G[0,1e5] F[0,1e5]`` on 200,001 samples would need 10^10 entries (80 GB).
Classical min/max reduce a strided view and need no such tensor (except Until's prefix minima).

* Without gradients (monitoring), a window node evaluates its ``n`` time steps in chunks of
  at most :data:`CHUNK_ENTRIES` entries, so memory stays bounded whatever the trace length.
* Beyond :data:`MAX_ENTRIES` entries (with or without gradients) the evaluation is refused
  *before* anything is allocated, with :class:`WindowTooLargeError` giving the estimate: with
  gradients every chunk would have to be kept for the backward pass, and without them the time
  grows with the entries (60-250 ns each on one core, measured with ``sound``).
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import Tensor

from stlctl.errors import UserError

CHUNK_ENTRIES = 2**22  # entries of one aggregation call without gradients (32 MB per float64 temporary)
MAX_ENTRIES = 2**26  # entries of all calls of one window node (0.5 GB per float64 temporary; ~5 s)
TEMPORARIES = 6  # tensors of the full size the sound aggregation keeps (gaps, weights, ... for the backward)


class WindowTooLargeError(UserError, ValueError):
    """A temporal operator's window is too long for this semantics on this many time steps."""


def estimate_bytes(entries: int, dtype: torch.dtype) -> int:
    """Peak memory of aggregating ``entries`` values at once (the full-size temporaries)."""
    return entries * torch.finfo(dtype).bits // 8 * TEMPORARIES


def check_entries(entries: int, dtype: torch.dtype, what: str, semantics: str) -> None:
    """Refuse (before allocating) a window node that would aggregate more than MAX_ENTRIES values."""
    if entries > MAX_ENTRIES:
        gb = estimate_bytes(entries, dtype) / 1e9
        advice = ("shorter intervals or traces" if semantics in ("classical", "boolean") else
                  "--semantics classical (exact; it streams over F and G windows) or shorter intervals or traces")
        raise WindowTooLargeError(
            f"{what}: the {semantics} semantics needs {entries:.3g} window entries here (about {gb:,.1f} GB at "
            f"once); stlctl's limit is {MAX_ENTRIES:.3g} entries. Use {advice}")


def chunked(fn: Callable[[int, int], Tensor], n: int, per_step: int, grad: bool) -> Tensor:
    """``fn(s, e)`` gives the node's trace on steps ``s..e-1``; concatenate chunks of CHUNK_ENTRIES.

    ``per_step``: entries aggregated per time step. With ``grad`` (a backward pass will follow)
    the whole range is one call: chunks would all be kept for the backward anyway.
    """
    if grad or n * per_step <= CHUNK_ENTRIES:
        return fn(0, n)
    step = max(1, CHUNK_ENTRIES // max(per_step, 1))
    return torch.cat([fn(s, min(n, s + step)) for s in range(0, n, step)], -1)


def needs_grad(*xs: Tensor) -> bool:
    """True when autograd records operations on any of ``xs``."""
    return torch.is_grad_enabled() and any(x.requires_grad for x in xs)
