"""Robustness engines side by side: stlctl vs stlcg++ (PyPI ``stlcgpp`` 0.0.2) vs rtamt 0.4.10.

One process, the same B = 200 random end-effector paths (37 samples, 3 channels), the Baxter-like
formula of ``shared/reference/paper-notes.md``::

    F[0,15] G[0,3] (p in pick) and F[18,33] G[0,3] (p in place)
    and G[0,36] (pz >= -0.05) and G[0,36] ((px-0.5)^2 + py^2 + (pz-0.3)^2 >= 0.01)

Before timing, the script checks that every engine gives the same classical value on every signal
(and that stlcg++'s logsumexp equals stlctl's ``lse`` at the same temperature). Times are medians
of repeated blocks after warm-up, in one thread. Run: ``.venv/bin/python benchmarks/robustness.py``
(``make bench`` installs stlcgpp first). ``--quick`` runs fewer repeats.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import subprocess
import time
from collections.abc import Callable

import torch

from stlctl.spec import ast as A
from stlctl.spec.robustness import compile_formula

B, T1, TEMP, NU = 200, 37, 10.0, 5.0
PICK = ((0.65, 0.50, -0.12), (0.75, 0.60, -0.02))
PLACE = ((0.65, 0.05, -0.12), (0.75, 0.15, -0.02))


# ---------------------------------------------------------------- the formula, three ways


def stlctl_formula() -> A.Formula:
    p = A.Signal("p", 3)
    px, py, pz = (A.Index(p, i) for i in range(3))

    def ge(mu_lhs: A.Expr, c: float) -> A.Predicate:
        return A.Predicate(mu=A.BinOp("-", mu_lhs, A.Num(c)), lhs=mu_lhs, op=">=", rhs=A.Num(c))

    def sq(e: A.Expr) -> A.Expr:
        return A.BinOp("^", e, A.Num(2.0))

    d2 = A.BinOp("+", A.BinOp("+", sq(A.BinOp("-", px, A.Num(0.5))), sq(py)), sq(A.BinOp("-", pz, A.Num(0.3))))
    pick, place = A.Box("pick", *PICK), A.Box("place", *PLACE)
    return A.And((
        A.Eventually(0, 15, A.Always(0, 3, A.InRegion(p, pick))),
        A.Eventually(18, 33, A.Always(0, 3, A.InRegion(p, place))),
        A.Always(0, 36, ge(pz, -0.05)),
        A.Always(0, 36, ge(d2, 0.01)),
    ))


def stlcgpp_formula():
    from stlcgpp import formula as sf

    def comp(i: int, name: str) -> sf.Predicate:
        return sf.Predicate(name, lambda s: s[..., i])

    px, py, pz = comp(0, "px"), comp(1, "py"), comp(2, "pz")

    def box(lo, hi):
        f = sf.GreaterThan(px, lo[0]) & sf.LessThan(px, hi[0])
        f = f & sf.GreaterThan(py, lo[1]) & sf.LessThan(py, hi[1])
        return f & sf.GreaterThan(pz, lo[2]) & sf.LessThan(pz, hi[2])

    d2 = sf.Predicate("d2", lambda s: (s[..., 0] - 0.5) ** 2 + s[..., 1] ** 2 + (s[..., 2] - 0.3) ** 2)
    return (sf.Eventually(sf.Always(box(*PICK), [0, 3]), [0, 15])
            & sf.Eventually(sf.Always(box(*PLACE), [0, 3]), [18, 33])
            & sf.Always(sf.GreaterThan(pz, -0.05), [0, 36])
            & sf.Always(sf.GreaterThan(d2, 0.01), [0, 36]))


def rtamt_spec():
    import rtamt

    spec = rtamt.StlDiscreteTimeOfflineSpecification()
    for v in ("px", "py", "pz"):
        spec.declare_var(v, "float")

    def box(lo, hi):
        return " and ".join(f"({c} >= {lo[i]}) and ({c} <= {hi[i]})" for i, c in enumerate(("px", "py", "pz")))

    spec.spec = (f"(eventually[0:15] always[0:3] ({box(*PICK)})) and (eventually[18:33] always[0:3] ({box(*PLACE)}))"
                 " and (always[0:36] (pz >= -0.05))"
                 " and (always[0:36] ((px - 0.5)*(px - 0.5) + py*py + (pz - 0.3)*(pz - 0.3) >= 0.01))")
    spec.parse()
    return spec


# ---------------------------------------------------------------- data and timing


def random_paths(n: int, seed: int = 0) -> torch.Tensor:
    """Noisy paths start -> pick box -> place box at table height; about 40% satisfy the formula.

    The boxes reach below the table (z < -0.05), so the paths aim at z = -0.035, between the table
    and the boxes' tops. Robustness values are ~1e-2, the scale of the paper's Table I.
    """
    g = torch.Generator().manual_seed(seed)
    start = torch.tensor([0.75, 0.35, 0.10], dtype=torch.float64)
    pick = torch.tensor([0.70, 0.55, -0.035], dtype=torch.float64)
    place = torch.tensor([0.70, 0.10, -0.035], dtype=torch.float64)
    t = torch.arange(T1, dtype=torch.float64)
    w1 = (t / 6).clamp(0, 1)[:, None]
    w2 = ((t - 14) / 6).clamp(0, 1)[:, None]
    base = start + w1 * (pick - start) + w2 * (place - pick)  # (T1, 3)
    jitter = torch.tensor([0.03, 0.03, 0.008], dtype=torch.float64) * torch.randn(n, 1, 3, generator=g,
                                                                                  dtype=torch.float64)
    drift = torch.tensor([0.005, 0.005, 0.002], dtype=torch.float64) * torch.randn(
        n, T1, 3, generator=g, dtype=torch.float64).cumsum(1)
    return (base + jitter + drift).float()


def interleaved_ms(fns: dict[str, Callable[[], object]], block_s: float, blocks: int) -> dict[str, float]:
    """Median per-call time (ms) of each function, over ``blocks`` rounds that time one block of
    every function in turn: on a shared machine each engine then sees the same background load."""
    inner = {}
    for name, fn in fns.items():
        for _ in range(3):  # warm-up
            fn()
        t0 = time.perf_counter()
        fn()
        inner[name] = max(1, int(block_s / max(time.perf_counter() - t0, 1e-6)))
    times: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(blocks):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            for _ in range(inner[name]):
                fn()
            times[name].append((time.perf_counter() - t0) / inner[name])
    return {name: 1e3 * statistics.median(v) for name, v in times.items()}


def fwd_bwd(f: Callable[[torch.Tensor], torch.Tensor], x: torch.Tensor) -> Callable[[], None]:
    def run() -> None:
        xx = x.detach().requires_grad_(True)
        f(xx).sum().backward()

    return run


def machine() -> str:
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=False).stdout
        model = next((ln.split(":", 1)[1].strip() for ln in out.splitlines() if ln.startswith("Model name")), "")
    except OSError:
        model = platform.processor()
    import os

    return f"{model or 'unknown CPU'}, {os.cpu_count()} cores, torch {torch.__version__}, 1 thread"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats (a smoke run)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    block, blocks = (0.02, 5) if args.quick else (0.1, 21)

    x = random_paths(B)  # float32 (B, 37, 3)
    x1 = x[:1]
    ours = {s: compile_formula(stlctl_formula(), s, nu=NU, temperature=TEMP) for s in ("classical", "sound", "lse")}

    def st(sem: str) -> Callable[[torch.Tensor], torch.Tensor]:
        rob = ours[sem]
        return lambda s: rob({"p": s})

    cg = stlcgpp_formula()

    def cg_fn(method: str) -> Callable[[torch.Tensor], torch.Tensor]:
        return torch.vmap(lambda s: cg.robustness(s, approx_method=method, temperature=TEMP))

    spec = rtamt_spec()
    tt = list(range(T1))

    def rt_one(s: torch.Tensor) -> float:
        a = s.tolist()
        d = {"time": tt, "px": [r[0] for r in a], "py": [r[1] for r in a], "pz": [r[2] for r in a]}
        return spec.evaluate(d)[0][1]

    def rt_batch(xs: torch.Tensor) -> list[float]:
        return [rt_one(s) for s in xs]

    # ---- agreement before timing
    with torch.no_grad():
        v_ours = st("classical")(x).double()
        v_cg = cg_fn("true")(x).double()
        v_rt = torch.tensor(rt_batch(x), dtype=torch.float64)
        v_lse, v_cg_lse = st("lse")(x).double(), cg_fn("logsumexp")(x).double()
        v_sound = st("sound")(x).double()
    agree = {
        "stlcg++ classical": (v_cg - v_ours).abs().max().item(),
        "rtamt classical": (v_rt - v_ours).abs().max().item(),
        "stlcg++ logsumexp vs stlctl lse": (v_cg_lse - v_lse).abs().max().item(),
    }
    for k, v in agree.items():
        if v > 1e-5:
            raise SystemExit(f"engines disagree ({k}): max |diff| = {v:.3g}")
    sat = (v_ours > 0).double().mean().item()
    lse_wrong = ((v_lse > 0) != (v_ours > 0)).double().mean().item()
    sound_wrong = (torch.sign(v_sound) != torch.sign(v_ours)).double().mean().item()

    # ---- timing (interleaved per case)
    with torch.no_grad():
        t1 = interleaved_ms({"ours": lambda: st("classical")(x1),
                             "cg": lambda: cg.robustness(x1[0], approx_method="true"),
                             "rt": lambda: rt_one(x1[0])}, block, blocks)
        t200 = interleaved_ms({"ours": lambda: st("classical")(x), "traces": lambda: ours["classical"].traces({"p": x}),
                               "cg": lambda: cg_fn("true")(x)}, block, blocks)
        rt200 = interleaved_ms({"rt": lambda: rt_batch(x)}, 0.0, 3)["rt"]
    ts = interleaved_ms({
        "sound": fwd_bwd(st("sound"), x),
        "sound_tr": fwd_bwd(lambda s: ours["sound"].traces({"p": s})["root"][:, 0], x),
        "lse": fwd_bwd(st("lse"), x),
        "cg_lse": fwd_bwd(cg_fn("logsumexp"), x),
        "cg_soft": fwd_bwd(cg_fn("softmax"), x),
    }, block, blocks)
    c1, cg1, rt1 = t1["ours"], t1["cg"], t1["rt"]
    c200, tr200, cg200 = t200["ours"], t200["traces"], t200["cg"]
    s_sound, s_sound_tr, s_lse, cg_lse, cg_soft = (ts[k] for k in ("sound", "sound_tr", "lse", "cg_lse", "cg_soft"))

    table = [
        ("classical fwd, B=1", "stlctl classical", c1, [("stlcg++", cg1), ("rtamt", rt1)]),
        ("classical fwd, B=200", "stlctl classical", c200, [("stlcg++ vmap", cg200), ("rtamt (loop)", rt200)]),
        ("classical, all traces, B=200", "stlctl classical .traces()", tr200, []),
        ("smooth fwd+bwd, B=200", "stlctl sound (nu=5)", s_sound,
         [("stlcg++ vmap logsumexp", cg_lse), ("stlcg++ vmap softmax", cg_soft)]),
        ("smooth fwd+bwd, B=200", "stlctl sound .traces()", s_sound_tr,
         [("stlcg++ vmap logsumexp", cg_lse), ("stlcg++ vmap softmax", cg_soft)]),
        ("smooth fwd+bwd, B=200", "stlctl lse (tau=10)", s_lse,
         [("stlcg++ vmap logsumexp", cg_lse), ("stlcg++ vmap softmax", cg_soft)]),
    ]
    print(f"machine: {machine()}")
    print(f"signals: B={B}, {T1} samples, 3 channels; classical satisfaction rate {sat:.0%}; "
          f"wrong sign: lse (tau={TEMP:g}) {lse_wrong:.0%}, sound (nu={NU:g}) {sound_wrong:.0%}")
    print("agreement (max |diff|): " + ", ".join(f"{k} {v:.1e}" for k, v in agree.items()))
    print()
    head = f"| {'case':<29} | {'stlctl':<27} | {'ms':>7} | {'peer':<23} | {'ms':>7} | {'peer/stlctl':>11} |"
    print(head)
    print("|" + "|".join("-" * (len(c)) for c in head.split("|")[1:-1]) + "|")
    for case, engine, ms, peers in table:
        if not peers:
            print(f"| {case:<29} | {engine:<27} | {ms:7.3f} | {'':<23} | {'':>7} | {'':>11} |")
        for name, pm in peers:
            print(f"| {case:<29} | {engine:<27} | {ms:7.3f} | {name:<23} | {pm:7.3f} | {pm / ms:10.1f}x |")
    fastest_smooth = min(cg_lse, cg_soft)
    print()
    print(f"goal classical B=200 >= 5x faster than stlcg++ vmap: {cg200 / c200:.1f}x "
          f"({'met' if cg200 / c200 >= 5 else 'MISSED'})")
    print(f"goal sound fwd+bwd >= 2x faster than stlcg++'s fastest smooth mode: {fastest_smooth / s_sound:.1f}x "
          f"({'met' if fastest_smooth / s_sound >= 2 else 'MISSED'})")


if __name__ == "__main__":
    main()
