"""A measured alternative to ``stlctl.learn.improve.rollout``: the rollout as one autograd node (issue 14 §3).

Not used by stlctl: kept so that ``benchmarks/learning.py`` can time it side by side with the
autograd rollout, and ``tests/test_improve_fast.py`` can check that it computes the same numbers.
Result on the 2-core Xeon (docs/benchmarks/learning.md): 0.95-1.0x the autograd path's time at
M = 200 (Baxter, T = 36, LSTM 3 x 64), ~1.25x faster at M = 20. At M = 200 the step is bound by
its arithmetic (~5 GFLOP of float32 matrix products per iteration), not by per-op overhead, so
fewer ops do not make it faster; the 60 ms goal is below the matrix products' own time here.

What it does: the forward runs the same torch calls as ``rollout`` into preallocated buffers
without autograd (``exact=True``: the same calls in the same order, states bit-identical;
default: each LSTM layer's two products ``z W_ih + h W_hh`` as one ``[z, h] [W_ih; W_hh]``, equal
to float rounding), and the backward runs the adjoint recursion by hand, backwards over ``t``::

    dx_t  = dJ/dx_t + dy_t + (dF~, dG~ through the MLPs) / s_x + W_ih^1 dA_t^1      y_t = pre-projection x_(t+1)
    dA_t^k = LSTM cell adjoint (gates i, f, o, g) from dh_t^k = dz_t^(k+1) + dh^k(t+1)-recurrent, dc_t^k

with the weight gradients left out of the loop: each layer's ``dW = V^T dA`` is one GEMM over all
``T * M`` rows at the end (``V_t = [z_t, h_(t-1)]``), instead of ``T`` small ones. Gradients equal
autograd's to float32 rounding, not bit for bit (a sum over ``T`` in another order).

Model weights get no gradient (Alg. 2 freezes them); the clamp of the sin/cos radius at 1e-8 is
treated as inactive in the backward. Every buffer follows ``x0``'s device and dtype.
"""

from __future__ import annotations

import time
from typing import Any

import torch
from torch import Tensor

from stlctl.learn.dynamics import DynamicsModel, renormalise_sincos
from stlctl.learn.policy import LSTMPolicy


def _mlp_forward(x: Tensor, mlp: Any, masks: Any) -> tuple[Tensor, list[Tensor]]:
    """``_MLP.forward`` op for op; also the per-layer backward factors ``mask * 1[relu > 0]``."""
    factors = []
    for i, layer in enumerate(mlp.hidden):
        x = torch.relu(torch.addmm(layer.bias, x, layer.weight.t()))
        if masks is not None:
            x = x * masks[i]
            factors.append(torch.sign(x).mul_(masks[i]))  # x >= 0: sign is 1[x > 0], no bool cast
        else:
            factors.append(torch.sign(x))
    return torch.addmm(mlp.out.bias, x, mlp.out.weight.t()), factors


def _mlp_backward(d_out: Tensor, mlp: Any, factors: list[Tensor]) -> Tensor:
    """Gradient at the MLP's input from the gradient at its output (weights frozen)."""
    d = d_out.mm(mlp.out.weight)
    for layer, k in zip(reversed(mlp.hidden), reversed(factors), strict=True):
        d = (d * k).mm(layer.weight)
    return d


class _Rollout(torch.autograd.Function):
    """Inputs: a plan dict (policy sizes, model), ``x0``, masks (tuple), then the step weights flat."""

    @staticmethod
    def forward(ctx: Any, plan: dict[str, Any], x0: Tensor, masks: Any, *w: Tensor) -> Tensor:  # type: ignore[override]
        model: DynamicsModel = plan["model"]
        T, L, H = plan["T"], plan["L"], plan["H"]
        M, n = x0.shape
        layers = [w[3 * k: 3 * k + 3] for k in range(L)]
        head_w, head_b, mid, half = w[3 * L:]
        kw = {"device": x0.device, "dtype": x0.dtype}
        ins = [n] + [H] * (L - 1)
        V = [torch.zeros(T + 1, M, ins[k] + H, **kw) for k in range(L)]  # [z_t, h_(t-1)] per layer
        C = [torch.zeros(T + 1, M, H, **kw) for _ in range(L)]
        S = [torch.empty(T, M, 4 * H, **kw) for _ in range(L)]  # activated gates (i, f, o, g)
        TC = [torch.empty(T, M, H, **kw) for _ in range(L)]
        TH = torch.empty(T, M, head_b.shape[0], **kw)
        X = torch.empty(T + 1, M, n, **kw)
        X[0] = x0
        exact = plan["exact"]
        w_cat = [torch.cat([w_ih, w_hh], 0) for w_ih, w_hh, _ in layers]
        kf = len(model.hidden_sizes)
        mf, mg = (None, None) if masks is None else (masks[:kf], masks[kf:])
        saved_model: list[tuple[Any, ...]] = []
        pairs = model.sincos_pairs
        si, ci = _pair_index(pairs, x0.device)
        for t in range(T):
            x = X[t]
            V[0][t, :, :n] = x
            for k, (w_ih, w_hh, b) in enumerate(layers):
                a = S[k][t]
                if exact or t == 0:  # rollout's two products (h_(-1) = 0 adds exact zeros: skipped)
                    torch.addmm(b, V[k][t, :, :ins[k]], w_ih, out=a)
                    if t > 0:
                        a.addmm_(V[k][t, :, ins[k]:], w_hh)
                else:  # one product [z, h] [W_ih; W_hh]: a K = in + H GEMM runs ~2x faster than two
                    torch.addmm(b, V[k][t], w_cat[k], out=a)
                a[:, :3 * H].sigmoid_()
                a[:, 3 * H:].tanh_()
                i, f, o, g = a[:, :H], a[:, H:2 * H], a[:, 2 * H:3 * H], a[:, 3 * H:]
                c = C[k][t + 1]
                torch.mul(f, C[k][t], out=c).addcmul_(i, g)
                h = V[k][t + 1, :, ins[k]:]
                torch.mul(o, torch.tanh(c, out=TC[k][t]), out=h)
                if k + 1 < L:
                    V[k + 1][t, :, :H] = h
            th = torch.tanh(torch.addmm(head_b, V[L - 1][t + 1, :, ins[L - 1]:], head_w), out=TH[t])
            u = torch.addcmul(mid, half, th)
            # DynamicsModel.forward, op for op
            xs = (x - model.x_mean) / model.x_std
            f_out, kF = _mlp_forward(xs, model.f_net, mf)
            g_out, kG = _mlp_forward(xs, model.g_net, mg)
            g_out = g_out.reshape(M, model.n, model.m)
            ut = u / model.u_scale
            delta = f_out + (g_out @ ut.unsqueeze(-1)).squeeze(-1)
            y = x + model.d_mean + model.d_std * delta
            X[t + 1] = renormalise_sincos(y, model.sincos_pairs)
            r = None
            if pairs:  # the pre-projection radius, for the adjoint
                ys, yc = y.index_select(-1, si), y.index_select(-1, ci)
                r = torch.sqrt(ys * ys + yc * yc).clamp_min(1e-8)
            saved_model.append((kF, kG, g_out, ut, r))
        ctx.plan, ctx.V, ctx.C, ctx.S, ctx.TC, ctx.TH, ctx.X = plan, V, C, S, TC, TH, X
        ctx.saved_model, ctx.w, ctx.w_cat = saved_model, w, w_cat
        return X.transpose(0, 1).contiguous()

    @staticmethod
    def backward(ctx: Any, grad: Tensor) -> Any:  # type: ignore[override]
        plan, V, C, S, TC, TH, X, w = ctx.plan, ctx.V, ctx.C, ctx.S, ctx.TC, ctx.TH, ctx.X, ctx.w
        model: DynamicsModel = plan["model"]
        T, L, H = plan["T"], plan["L"], plan["H"]
        M, n = X.shape[1], X.shape[2]
        head_w, head_b, mid, half = w[3 * L:]
        ins = [n] + [H] * (L - 1)
        w_cat_t = [wc.t() for wc in ctx.w_cat]  # (4H, in + H)
        dS = grad.transpose(0, 1)
        DG = [torch.empty(T, M, 4 * H, dtype=grad.dtype, device=grad.device) for _ in range(L)]
        DU = torch.empty(T, M, head_b.shape[0], dtype=grad.dtype, device=grad.device)
        DA = torch.empty_like(DU)
        dh: list[Tensor | None] = [None] * L
        dc: list[Tensor | None] = [None] * L
        si, ci = _pair_index(model.sincos_pairs, grad.device)
        dx = dS[T]
        for t in reversed(range(T)):
            kF, kG, g_out, ut, r = ctx.saved_model[t]
            dy = dx if r is None else _sincos_backward(dx, X[t + 1], r, si, ci)
            dd = dy * model.d_std
            du = (g_out.transpose(1, 2) @ dd.unsqueeze(-1)).squeeze(-1) / model.u_scale
            dg = (dd.unsqueeze(-1) * ut.unsqueeze(1)).reshape(M, -1)
            dxs = _mlp_backward(dd, model.f_net, kF) + _mlp_backward(dg, model.g_net, kG)
            dx = dS[t] + dy + dxs / model.x_std
            DU[t] = du
            da = torch.mul(du * half, 1.0 - TH[t] * TH[t], out=DA[t])
            dz = da.mm(head_w.t())
            for k in reversed(range(L)):
                a = S[k][t]
                i, f, o, g = a[:, :H], a[:, H:2 * H], a[:, 2 * H:3 * H], a[:, 3 * H:]
                tc = TC[k][t]
                dhk = dz if dh[k] is None else dz + dh[k]
                dck = dhk * o * (1.0 - tc * tc)
                if dc[k] is not None:
                    dck += dc[k]
                e = DG[k][t]
                torch.mul(dck, g, out=e[:, :H])
                torch.mul(dck, C[k][t], out=e[:, H:2 * H])
                torch.mul(dhk, tc, out=e[:, 2 * H:3 * H])
                torch.mul(dck, i, out=e[:, 3 * H:])
                e[:, :3 * H].mul_(a[:, :3 * H] * (1.0 - a[:, :3 * H]))
                e[:, 3 * H:].mul_(1.0 - g * g)
                dc[k] = dck * f
                dv = e.mm(w_cat_t[k])
                dz, dh[k] = dv[:, :ins[k]], dv[:, ins[k]:]
            dx = dx + dz
        grads: list[Tensor | None] = []
        for k in range(L):
            gw = V[k][:T].reshape(T * M, -1).t().mm(DG[k].reshape(T * M, 4 * H))
            grads += [gw[:ins[k]], gw[ins[k]:], DG[k].sum((0, 1))]
        hL = V[L - 1][1:, :, ins[L - 1]:].reshape(T * M, H)
        grads += [hL.t().mm(DA.reshape(T * M, -1)), DA.sum((0, 1)), DU.sum((0, 1)), (DU * TH).sum((0, 1))]
        needs = ctx.needs_input_grad[3:]
        grads = [g if need else None for g, need in zip(grads, needs, strict=True)]
        return (None, dx if ctx.needs_input_grad[1] else None, None, *grads)


def _pair_index(pairs: Any, device: torch.device) -> tuple[Tensor, Tensor]:
    return (torch.tensor([p[0] for p in pairs], device=device, dtype=torch.long),
            torch.tensor([p[1] for p in pairs], device=device, dtype=torch.long))


def _sincos_backward(dx: Tensor, out: Tensor, r: Tensor, si: Tensor, ci: Tensor) -> Tensor:
    """Adjoint of :func:`renormalise_sincos`: per pair ``o = y / |y|``, ``dy = (do - o (o . do)) / |y|``."""
    os_, oc = out.index_select(-1, si), out.index_select(-1, ci)
    ds, dc = dx.index_select(-1, si), dx.index_select(-1, ci)
    dot = os_ * ds + oc * dc
    dy = dx.index_copy(-1, si, (ds - os_ * dot) / r)
    return dy.index_copy(-1, ci, (dc - oc * dot) / r)


def fused_rollout(policy: LSTMPolicy, model: DynamicsModel, x0: Tensor, masks: Any, horizon: int,
                  exact: bool = False) -> Tensor:
    """Closed-loop states ``(M, T+1, n)``, equal to :func:`stlctl.learn.improve.rollout` bit for bit;
    one autograd node whose backward is the hand-written BPTT above."""
    sw = policy.step_weights()
    flat = [t for layer in sw.layers for t in layer] + [sw.head_w, sw.head_b, sw.mid, sw.half]
    plan = {"model": model, "T": int(horizon), "L": policy.layers, "H": policy.width, "exact": bool(exact)}
    return _Rollout.apply(plan, x0, masks, *flat)


def product_times(M: int, T: int = 36, n: int = 14, m: int = 7, H: int = 64, L: int = 3, h: int = 128,
                   reps: int = 5) -> tuple[list[float], list[float], float]:
    """The matrix products of one improvement iteration alone, back to back on preallocated operands:
    per step the policy's ``2L`` gate products and head, both model MLPs; in the backward each
    product's input gradient, and the weight gradient of the policy's. No implementation that
    computes these products one step at a time can be faster. Returns wall and CPU seconds per
    repetition, and the GFLOP of one."""
    shapes = [(n, 4 * H, True), *[(H, 4 * H, True)] * (2 * L - 1), (H, m, True),
              (n, h, False), (h, h, False), (h, n, False), (n, h, False), (h, h, False), (h, n * m, False)]
    ops = [(torch.randn(M, k), torch.randn(k, N), torch.randn(M, N), w) for k, N, w in shapes]
    flop = 2.0 * M * T * sum(k * N * (3 if w else 2) for k, N, w in shapes) / 1e9

    def run() -> None:
        for _ in range(T):
            for A, B, _, _ in ops:
                A.mm(B)
        for _ in range(T):
            for A, B, G, w in ops:
                G.mm(B.t())
                if w:
                    A.t().mm(G)

    run()
    wall, cpu = [], []
    for _ in range(reps):
        t0, c0 = time.perf_counter(), time.process_time()
        run()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return wall, cpu, flop
