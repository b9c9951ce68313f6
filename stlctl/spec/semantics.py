"""Aggregation operators of the three robustness semantics (classical, sound, lse).

Every semantics provides a conjunction and a disjunction that reduce the **last** dimension of a
tensor, and an inclusive prefix conjunction used by Until:

* ``and_(r)``: one n-ary aggregation ``AND(r_1..r_m)``; entries equal to ``+inf`` are *absent*
  (they do not change the value beyond relative weights of exp(-50), and callers create them as
  constants, so no gradient flows through them; at least one entry must be finite).
* ``or_(r)``: ``OR(r_1..r_m) = -AND(-r)``; ``-inf`` entries are absent.
* ``prefix_and(w, start)``: ``out[..., k - start] = AND(w_0..w_k)`` for ``k = start..K-1``.

Semantics (classical Donzé–Maler, the sound Varnai–Dimarogonas form, stlcg's logsumexp):

* ``classical``: exact ``min`` / ``max`` (``torch.amin/amax``, which split the gradient equally
  between tied entries). The Until prefix uses ``torch.cummin``, which gives a tie's gradient to
  one entry.
* ``sound``: Varnai–Dimarogonas (ACC 2020). With ``s = min r``, relative gaps
  ``g_i = (r_i - s)/|s| >= 0`` and weights ``w = softmax(-nu g)``::

      AND(r) = s * sum_i w_i (1 + g_i)       if s > 0   (= sum_i w_i r_i)
      AND(r) = s * sum_i w_i exp(-g_i)       if s < 0   (= sum_i w_i s e^{r~_i}, r~_i = -g_i)
      AND(r) = s                             if s = 0

  This is the three-branch formula of §3.1 written with one set of weights for both signs
  (``r~ = (r - s)/s`` equals ``+g`` or ``-g``). Because the arg-min has weight >= 1/m, the factor
  multiplying ``s`` is >= 1/m > 0, so ``sign AND(r) == sign min(r)`` exactly (soundness).
  It is evaluated by a fused autograd function with an analytic backward (gradcheck-tested);
  weights below ``exp(-50)`` relative to the arg-min's are treated as exactly that small.
* ``lse``: ``AND(r) = -logsumexp(-tau r)/tau``, ``OR(r) = logsumexp(tau r)/tau`` (stlcg-style,
  not sound; biased by at most ``ln(m)/tau``).
"""

from __future__ import annotations

import math

import torch
from torch import Tensor
from torch.autograd.function import once_differentiable

from stlctl.errors import UserError

# Weights exp(-nu g) below exp(-50) (2e-22) are negligible next to the arg-min's weight 1 in both
# float32 and float64, so relative gaps are clamped at 50/nu. That keeps every weight, and every
# product of a weight with the O(1e-10..1) factors of the backward, a normal float: float32
# arithmetic on subnormals (below 1.2e-38 = exp(-87)) is 30-70x slower on x86 (measured), and
# clamping at exp(-80) still left products in that range. It also turns +inf ("absent") entries and
# huge gaps (|s| = 1e-30 next to 1e6) into finite numbers, so every product in the backward is finite.
_LOG_TINY = 50.0


class _VarnaiAnd(torch.autograd.Function):
    """Fused Varnai–Dimarogonas conjunction over the last dim with an analytic backward.

    Forward, with ``g = (r - s)/|s|`` (clamped), ``e = exp(-nu g)``, ``Z = sum e``::

        s > 0:  H = sum e (1 + g) / Z = 1 + sum(e g) / Z
        s < 0:  H = sum e exp(-g) / Z = sum exp(-(nu+1) g) / Z
        f = s * H   (H := 1 at s = 0)

    Backward: writing ``h(g) = 1 + g`` or ``e^{-g}``, ``sigma = sign(s)``, the chain rule through
    ``g_i`` gives ``c_i = dH/dg_i = (e_i/Z)(h'(g_i) - nu (h(g_i) - H))`` and::

        df/dr_i = sigma c_i + t_i (H - sum_j c_j (sigma + g_j))

    with ``t`` the gradient of ``s = min r`` (``1/k`` on each of ``k`` tied minima, like
    ``torch.amin``). In both branches ``c = alpha e + beta q`` with ``q = e g`` (s > 0) or
    ``exp(-(nu+1) g)`` (s < 0) and per-row ``alpha, beta``. At ``s = 0`` the value is ``s`` itself,
    so the gradient is ``t`` (the limit from either side, P5), never a vanishing constant.
    """

    @staticmethod
    def forward(ctx, r: Tensor, nu: float) -> Tensor:  # type: ignore[override]
        s = r.amin(-1, keepdim=True)
        pos = s > 0
        # |s| floored at the smallest normal float: at s == 0 the gaps overflow to inf and are
        # clamped, harmlessly, because the value there is s itself (H := 1 below).
        scale = s.abs().clamp_(min=torch.finfo(r.dtype).tiny)
        g = (r - s).div_(scale).clamp_(max=_LOG_TINY / nu)
        e = (g * (-nu)).exp_()
        Z = e.sum(-1, keepdim=True)
        q = torch.where(pos, e * g, (g * (-(nu + 1.0))).clamp_(min=-_LOG_TINY).exp_())
        H = (q.sum(-1, keepdim=True) / Z).add_(pos).masked_fill_(s == 0, 1.0)
        ctx.save_for_backward(r, s, g, e, q, Z, H)
        ctx.nu = nu
        return (s * H).squeeze(-1)

    @staticmethod
    @once_differentiable
    def backward(ctx, grad: Tensor):  # type: ignore[override]
        r, s, g, e, q, Z, H = ctx.saved_tensors
        nu = ctx.nu
        posf = (s > 0).to(r.dtype)
        sigma = torch.sign(s)
        lz = sigma.abs() / Z  # 0 where s == 0: no dependence through the gaps there
        # c = alpha e + beta q;  s > 0: alpha = (1 + nu (H - 1))/Z, beta = -nu/Z
        #                        s < 0: alpha = nu H / Z,          beta = -(nu + 1)/Z
        alpha = torch.addcmul(H * nu * lz, posf, lz, value=1.0 - nu)
        beta = (posf - (nu + 1.0)).mul_(lz)
        c = torch.addcmul(e * alpha, q, beta)
        ds = torch.addcmul(H - (c * g).sum(-1, keepdim=True), sigma, c.sum(-1, keepdim=True), value=-1.0)
        ties = (r == s).to(r.dtype)
        gi = grad.unsqueeze(-1)
        share = (gi * ds).div_(ties.sum(-1, keepdim=True))
        return torch.addcmul(c * (gi * sigma), ties, share), None


def _where_overflowed(soft: Tensor, exact: Tensor) -> Tensor:
    """``soft`` where it is finite, else ``exact`` (the classical min or max) where that is finite.

    ``tau * r`` overflows float64 only for ``|r| > 1.8e308 / tau``; there the soft value differs from
    the exact one by at most ``log(n) / tau``, far below one ulp of ``r``, so the exact value *is* the
    answer (it was NaN or inf)."""
    bad = ~torch.isfinite(soft) & torch.isfinite(exact)
    return torch.where(bad, exact, soft) if bool(bad.any()) else soft


class _SoftMax(torch.autograd.Function):
    """``logsumexp(tau r)/tau`` over the last dim; the backward reuses the forward's softmax weights.

    Exponents are clamped at -50 (weights relative to the maximum's, < 2e-22): float32 ``exp`` is
    30-70x slower in its subnormal/underflow range (measured). ``torch.logsumexp`` cannot be told
    this, and it recomputes ``exp`` in its backward.
    """

    @staticmethod
    def forward(ctx, r: Tensor, tau: float) -> Tensor:  # type: ignore[override]
        x = r * tau
        m = x.amax(-1, keepdim=True)
        z = (x - m).clamp_(min=-_LOG_TINY).exp_()
        Z = z.sum(-1, keepdim=True)
        ctx.save_for_backward(z, Z)
        out = ((Z.log() + m) / tau).squeeze(-1)
        return _where_overflowed(out, r.amax(-1))

    @staticmethod
    @once_differentiable
    def backward(ctx, grad: Tensor):  # type: ignore[override]
        z, Z = ctx.saved_tensors
        return z * (grad.unsqueeze(-1) / Z), None


def varnai_and(r: Tensor, nu: float) -> Tensor:
    """Varnai–Dimarogonas sound smooth conjunction over the last dim (``+inf`` = absent)."""
    return _VarnaiAnd.apply(r, nu)


def varnai_or(r: Tensor, nu: float) -> Tensor:
    """Sound smooth disjunction ``-AND(-r)`` over the last dim (``-inf`` = absent)."""
    return -_VarnaiAnd.apply(-r, nu)


class Classical:
    """Exact min/max (Donzé–Maler)."""

    name = "classical"

    def and_(self, r: Tensor) -> Tensor:
        return torch.amin(r, dim=-1)

    def or_(self, r: Tensor) -> Tensor:
        return torch.amax(r, dim=-1)

    def prefix_and(self, w: Tensor, start: int) -> Tensor:
        return torch.cummin(w, dim=-1).values[..., start:]


class Sound:
    """Varnai–Dimarogonas semantics with hyperparameter ``nu`` (unit-free, P4)."""

    name = "sound"

    def __init__(self, nu: float) -> None:
        self.nu = float(nu)

    def and_(self, r: Tensor) -> Tensor:
        return _VarnaiAnd.apply(r, self.nu)

    def or_(self, r: Tensor) -> Tensor:
        return -_VarnaiAnd.apply(-r, self.nu)

    def prefix_and(self, w: Tensor, start: int) -> Tensor:
        # AND over a growing prefix is not a cumulative operation (the minimum, hence every relative
        # gap, changes with k), so build all prefixes at once: (..., K', K) with entries j > k
        # replaced by +inf ("absent"), then ONE aggregation over the last dim (§5.4, masking).
        K = w.shape[-1]
        k = torch.arange(start, K, device=w.device).unsqueeze(-1)
        absent = torch.arange(K, device=w.device) > k  # (K', K)
        full = w.unsqueeze(-2).expand(*w.shape[:-1], K - start, K)
        return _VarnaiAnd.apply(full.masked_fill(absent, float("inf")), self.nu)


class LogSumExp:
    """Logsumexp soft min/max with temperature ``tau`` (stlcg's ``scale``)."""

    name = "lse"

    def __init__(self, temperature: float) -> None:
        self.tau = float(temperature)

    def and_(self, r: Tensor) -> Tensor:
        return -_SoftMax.apply(-r, self.tau)

    def or_(self, r: Tensor) -> Tensor:
        return _SoftMax.apply(r, self.tau)

    def prefix_and(self, w: Tensor, start: int) -> Tensor:
        # A soft-min over a prefix *is* cumulative: -logcumsumexp(-tau w)/tau (stable; no
        # differences of cumulative exponentials, which would cancel).
        soft = torch.logcumsumexp(w * (-self.tau), dim=-1)[..., start:] * (-1.0 / self.tau)
        return _where_overflowed(soft, torch.cummin(w, dim=-1).values[..., start:])


class Boolean(Classical):
    """Boolean satisfaction: atoms become +1 (holds) / -1 (fails), then exact min/max.

    Non-strict comparisons (``>=``, ``<=``) and ``in`` (closed regions) hold at equality, strict
    ones and ``not in`` do not: the verdict at robustness exactly 0, which the sign cannot give.
    """

    name = "boolean"
    boolean = True


SEMANTICS = ("classical", "sound", "lse")


class SemanticsError(UserError, ValueError):
    """An unknown semantics, or a hyperparameter (``nu``, ``temperature``) that is not positive and finite."""


def _positive(value: float, option: str, what: str) -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 0):
        raise SemanticsError(f"{option} (the {what}) must be a positive, finite number, got {value!r}")
    return v


def make_semantics(name: str, *, nu: float = 5.0, temperature: float = 10.0) -> Classical | Sound | LogSumExp:
    """The aggregation operators of semantics ``name`` (one of :data:`SEMANTICS`, or ``boolean``)."""
    if name == "classical":
        return Classical()
    if name == "boolean":
        return Boolean()
    if name == "sound":
        return Sound(_positive(nu, "--nu", "sharpness of the sound semantics"))
    if name == "lse":
        return LogSumExp(_positive(temperature, "--temperature", "temperature of the lse semantics"))
    raise SemanticsError(f"unknown semantics {name!r}; choose one of {', '.join(SEMANTICS)}")
