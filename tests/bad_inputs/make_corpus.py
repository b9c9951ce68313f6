# ruff: noqa: E501 - one case per line reads best as a table
"""Writes the bad-input corpus: specs/*.stl (each says what it expects in its first lines), csv/,
robots/, traces_ok/ and cases.yaml. Run it from anywhere (``python tests/bad_inputs/make_corpus.py``)
after changing a case; the files it writes are committed, and ``test_bad_inputs.py`` reads them.
"""

from pathlib import Path

import yaml

D = Path(__file__).resolve().parent / "specs"
D.mkdir(parents=True, exist_ok=True)
# name: (body, expected substring after the file name (":line:col" or ""), needle, extra args)
R = "--robot unicycle"
cases = {
 # syntax
 "unclosed_paren": ("task = F[0, 3] (p in goal", ":2:", "ends in the middle", R),
 "missing_interval": ("task = F (x >= 0)", ":2:8", "needs a time interval", ""),
 "equals_compare": ("task = F[0, 3] (x = 1)", ":2:", "not a comparison", ""),
 "stray_char": ("task = F[0, 3] (x >= 1) $", ":2:25", "unexpected character", ""),
 "double_op": ("task = x >= >= 1", ":2:", "unexpected", ""),
 "empty_interval_comma": ("task = G[, 3] (x >= 0)", ":2:", "unexpected", ""),
 "keyword_as_name": ("const task = 1\ntask = x >= 0", ":2:7", "reserved word", ""),
 "operator_as_name": ("const U = 1\ntask = x >= U", ":2:7", "'U' is a keyword, never a name", ""),
 "doubled_and": ("task = x >= 0 and and x >= 1", ":2:19", "unexpected 'and'", ""),
 "trailing_and": ("task = x >= 0 and", ":2:", "ends in the middle", ""),
 "unbalanced_bracket": ("task = G[0, 3 (x >= 0)", ":2:", "unexpected", ""),
 "only_comment": ("# nothing here", "", "neither 'task' nor 'safety'", ""),
 "empty_statement": ("task =", ":2:", "ends in the middle", ""),
 "unit_typo": ("task = F[0, 3sec] (x >= 0)", ":2:14", "unknown unit 'sec'", "--dt 0.1"),
 # names and shapes
 "unknown_signal": ("task = F[0, 3] (q in goal)", ":2:17", "unknown name 'q'", R),
 "unknown_region": ("task = F[0, 3] (p in gaol)", ":2:22", "unknown name 'gaol'", R),
 "unknown_function": ("task = F[0, 3] (nrm(p) >= 1)", ":2:17", "unknown function", R),
 "redefined_const": ("const a = 1\nconst a = 2\ntask = x >= a", ":3:7", "already defined", ""),
 "redefined_signal": ("const p = 1\ntask = x >= 0", ":2:7", "signal of the robot", R),
 "reserved_word": ("const norm = 1\ntask = x >= 0", ":2:7", "reserved", ""),
 "task_twice": ("task = x >= 0\ntask = x >= 1", ":3:1", "defined twice", ""),
 "used_before_definition": ("task = F[0, 3] (x >= a)\nconst a = 1", ":2:22", "before its definition (line 3)", ""),
 "region_before_definition": ("task = F[0, 3] (p in r)\nregion r = box([0, 0], [1, 1])", ":2:22", "before its definition (line 4)", R),
 "let_recursive": ("let a = a and x >= 0\ntask = a", ":2:9", "inside its own definition", ""),
 "vector_compare": ("task = F[0, 3] (p >= 1)", ":2:17", "2-vector where a scalar", R),
 "component_of_scalar": ("task = heading.x >= 0", ":2:8", "no component", R),
 "component_out_of_range": ("task = p[5] >= 0", ":2:8", "out of range", R),
 "unknown_component": ("task = p.w >= 0", ":2:", "unknown component", R),
 "dim_mismatch_region": ("region r = box([0, 0, 0], [1, 1, 1])\ntask = F[0, 3] (p in r)", ":3:17", "3-dimensional", R),
 "add_vector_scalar": ("task = norm(p + 1) >= 0", ":2:13", "cannot add", R),
 "vector_times_vector": ("task = norm(p * p) >= 0", ":2:13", "multiply two vectors", R),
 "dot_scalar": ("task = dot(heading, heading) >= 0", ":2:8", "dot() needs two vectors", R),
 "sqrt_vector": ("task = sqrt(p) >= 0", ":2:8", "sqrt() needs a scalar", R),
 "abs_two_args": ("task = abs(x, y) >= 0", ":2:8", "takes 1 argument", ""),
 "min_mixed": ("task = min(p, 1) >= 0", ":2:8", "needs scalars", R),
 "formula_as_value": ("task = (x >= 0) + 1 >= 0", ":2:8", "expected a number", ""),
 "number_as_formula": ("task = F[0, 3] x", ":2:", "needs a formula", ""),
 "not_of_number": ("task = not 3", ":2:12", "needs a formula", ""),
 "in_number": ("task = x in 3", ":2:13", "needs a region", ""),
 "const_of_signal": ("const a = x + 1\ntask = x >= a", ":2:1", "needs a constant value", ""),
 "const_formula": ("const a = x >= 1\ntask = a", ":2:1", "must be a number", ""),
 "region_not_region": ("region r = 3\ntask = x >= 0", ":2:1", "must be box", ""),
 "box_wrong_order": ("region r = box([1, 1], [0, 0])\ntask = F[0,3] (p in r)", ":2:12", "exceeds the upper", R),
 "box_lengths": ("region r = box([0, 0], [1, 1, 1])\ntask = x >= 0", ":2:12", "differ in length", ""),
 "ball_radius_zero": ("region r = ball([0, 0], 0)\ntask = x >= 0", ":2:12", "must be positive", ""),
 "ball_radius_negative": ("region r = ball([0, 0], -1)\ntask = x >= 0", ":2:12", "must be positive", ""),
 "ball_vector_radius": ("region r = ball([0, 0], [1, 1])\ntask = x >= 0", ":2:12", "radius must be a scalar", ""),
 "box_of_signal": ("region r = box([x, 0], [1, 1])\ntask = y >= 0", ":2:12", "constant arguments", ""),
 "box_one_arg": ("region r = box([0, 0])\ntask = x >= 0", ":2:12", "takes 2 arguments", ""),
 "exponent_signal": ("task = x ^ y >= 0", ":2:8", "exponent must be a constant", ""),
 "pow_vector": ("task = norm(p ^ 2) >= 0", ":2:13", "needs scalars", R),
 "index_fraction": ("task = p[0.5] >= 0", ":2:10", "whole number", R),
 "duration_as_value": ("task = x >= 2s", ":2:8", "interval bound", "--dt 0.1"),
 "sqrt_negative_const": ("task = x >= sqrt(-1)", ":2:13", "negative constant", ""),
 "divide_by_zero": ("task = x >= 1 / 0", ":2:13", "cannot compute", ""),
 # intervals and time
 "interval_reversed": ("task = F[3, 1] (x >= 0)", ":2:9", "lower bound exceeds", ""),
 "interval_negative": ("task = F[-1, 3] (x >= 0)", ":2:", "negative", ""),
 "interval_fraction": ("task = F[0, 2.5] (x >= 0)", ":2:13", "not a whole number of steps", ""),
 "interval_not_multiple_of_dt": ("task = F[0, 0.35s] (x >= 0)", ":2:13", "not a whole", "--dt 0.1"),
 "interval_seconds_no_dt": ("task = F[0, 2s] (x >= 0)", ":2:13", "needs the control period dt", ""),
 "duration_plus_steps": ("const T = 1s\ntask = F[0, T + 1] (x >= 0)", ":3:13", "cannot add a duration and a scalar", "--dt 0.1"),
 "duration_times_signal": ("const T = 1s\ntask = F[0, T * x] (x >= 0)", ":3:13", "only by a constant number", "--dt 0.1"),
 "interval_signal": ("task = F[0, x] (x >= 0)", ":2:13", "constant number of steps", ""),
 "interval_huge": ("task = G[0, 1e12] (x >= 0)", ":2:13", "exceeds the limit", ""),
 "horizon_too_long": ("task = G[0, 31] (p.x >= 0)", ":2:", "needs 31 steps", R),
 "horizon_too_long_steps": ("task = G[0, 50] (x >= 0)", ":2:", "but a run has only 10", "--steps 10"),
 # non-finite numbers
 "power_complex": ("task = x >= (-1) ^ 0.5", ":2:13", "not a real number", ""),
 "bound_1e400": ("task = G[0, 1e400] (x >= 0)", ":2:13", "too large", ""),
 "seconds_1e400": ("task = G[0, 1e400s] (x >= 0)", ":2:13", "too large", "--dt 0.1"),
 "seconds_1e300": ("task = G[0, 1e300s] (x >= 0)", ":2:13", "exceeds the limit", "--dt 0.1"),
 "seconds_inf_steps": ("task = G[0, 1e300s] (x >= 0)", ":2:13", "not a finite number of steps", "--dt 1e-10"),
 "index_1e400": ("task = p[1e400] >= 0", ":2:10", "too large", R),
 "threshold_1e400": ("task = x >= 1e400", ":2:13", "too large", ""),
 "inf_minus_inf": ("task = x >= 1e308 * 10 - 1e308 * 10", ":2:13", "overflows", ""),
 "literal_inf_minus_inf": ("task = x >= 1e400 - 1e400", ":2:13", "too large", ""),
 "compare_nan": ("task = x >= nan", ":2:13", "must be finite", ""),
 "compare_nan_robot": ("safety = G[0, 30] (p.x >= nan)", ":2:", "", R),
 "compare_inf": ("task = x <= inf", ":2:13", "must be finite", ""),
 "box_corner_overflow": ("region r = box([0, 0], [1e308 * 10, 1])\ntask = F[0,3] (p in r)", ":2:", "overflows", R),
 "ball_radius_1e400": ("region r = ball([0, 0], 1e400)\ntask = F[0,3] (p in r)", ":2:25", "too large", R),
 "ball_radius_overflow": ("region r = ball([0, 0], 1e308 * 10)\ntask = F[0,3] (p in r)", ":2:25", "overflows", R),
 "ball_center_nan": ("region r = ball([0, 1e308 * 10 - 1e308 * 10], 1)\ntask = F[0,3] (p in r)", ":2:", "overflows", R),
 "norm_overflow": ("task = x >= norm([1e300, 1e300]) ^ 2", ":2:", "overflows", ""),
 "degrees_overflow": ("task = x >= 1e308deg * 1e10", ":2:", "overflows", ""),
 # safety classes (need --robot)
 "safety_abs": ("safety = G[0, 30] (abs(p.x) >= 1)", ":2:", "not affine or quadratic", R),
 "safety_disjunction": ("safety = G[0, 30] (p.x >= 1 or p.y >= 1)", ":2:", "", R),
 "safety_eventually": ("safety = F[0, 30] (p.x >= 1)", ":2:", "", R),
 "safety_cubic": ("safety = G[0, 30] (p.x * p.x * p.x >= 1)", ":2:", "", R),
 "safety_nested": ("safety = G[0, 10] G[0, 5] (p.x >= 1)", ":2:", "", R),
}
for name, (body, loc, needle, args) in cases.items():
    head = f"# expect: {loc} | {needle}\n" if not args else f"# expect: {loc} | {needle}\n"
    if args:
        head = f"# args: {args}\n" + head
        loc2 = loc
        # the args line shifts lines by one
        if loc.startswith(":"):
            parts = loc.split(":")
            parts[1] = str(int(parts[1]) + 1)
            loc2 = ":".join(parts)
        head = f"# args: {args}\n# expect: {loc2} | {needle}\n"
    (D / f"{name}.stl").write_text(head + body + "\n")
# deep nesting and size: generated text, too big to keep readable (still small files)
(D / "deep_not_G.stl").write_text("# expect: :2: | nests deeper than\ntask = " + "not G[0,1] " * 300 + "x >= 0\n")
(D / "deep_G.stl").write_text("# expect: :2: | nests deeper than\ntask = " + "G[0,1] " * 500 + "x >= 0\n")
(D / "deep_minus.stl").write_text("# expect: :2: | nests deeper than\ntask = " + "-" * 500 + "x >= 0\n")
(D / "deep_parens_sum.stl").write_text("# expect: :2: | nests deeper than\ntask = " + "(" * 300 + "x" + " + 1)" * 300 + " >= 0\n")
(D / "deep_until.stl").write_text("# expect: :2: | nests deeper than\ntask = " + "(x >= 0 U[0,1] " * 300 + "x >= 1" + ")" * 300 + "\n")
(D / "let_doubling.stl").write_text("# expect: : | nodes once its 'let' names\nlet a0 = x\n" + "".join(f"let a{i + 1} = a{i} + a{i}\n" for i in range(40)) + "task = a40 >= 0\n")
# encodings
(D / "latin1.stl").write_bytes("# expect:  | not UTF-8\ntask = F[0, 3] (x >= 0) # caf\xe9\n".encode("latin-1"))
(D / "binary.stl").write_bytes(bytes(range(256)) * 4)
(D / "utf16.stl").write_bytes("task = x >= 0\n".encode("utf-16"))
(D / "nul_bytes.stl").write_bytes(b"task = x >= 0\x00\x00\n")
(D / "empty.stl").write_text("")


# ---------------------------------------------------------------- CSV, descriptors, runs, options
B = Path(__file__).resolve().parent
(B / "csv").mkdir(parents=True, exist_ok=True)
(B / "robots").mkdir(parents=True, exist_ok=True)
(B / "traces_ok").mkdir(parents=True, exist_ok=True)
cases = []
TINY = [x for kv in ("n_init_runs=3", "runs_per_cycle=2", "eval_episodes=2", "eval_workers=1", "model.hidden=[16]",
                     "model.max_epochs=3", "policy.layers=1", "policy.width=8", "improve.n_rollouts=4",
                     "improve.max_iterations=2", "improve.min_iterations=1", "improve.val_size=4")
        for x in ("--set", kv)]  # should a bad case be accepted after all, it finishes in seconds

def case(id, argv, expect, exit=(1,), **kw):
    cases.append({"id": id, "argv": argv, "expect": expect, "exit": list(exit), **kw})

# ------------------------------------------------------------------ monitor: CSV files
(B / "traces_ok" / "g.stl").write_text("task = G[0, 2] (x >= 0.5)\n")
(B / "traces_ok" / "p.stl").write_text("task = G[0, 1] (p.y >= 0)\n")
(B / "traces_ok" / "ratio.stl").write_text("task = G[0, 1] (x / y >= 0)\n")
(B / "traces_ok" / "pow.stl").write_text("task = G[0, 1] (x ^ 0.3 >= 0)\n")
(B / "traces_ok" / "long.stl").write_text("task = G[0, 100000] F[0, 100000] (x >= 0.5)\n")
(B / "traces_ok" / "long_until.stl").write_text("task = (x >= 0) U[0, 100000] (x >= 0.5)\n")
(B / "traces_ok" / "ok.csv").write_text("t,x\n0,0.5\n0.1,0.7\n0.2,0.9\n")
(B / "traces_ok" / "g_seconds.stl").write_text("task = G[0, 0.2s] (x >= 0.5)\n")
csvs = {
  "header_only": ("t,x\n", "only a header row"),
  "empty": ("", "empty file"),
  "blank_lines": ("\n\n\n", "empty file"),
  "missing_py": ("t,p.x\n0,1\n0.1,2\n0.2,3\n", "no column p[1] or p.y"),
  "missing_x": ("t,y\n0,1\n0.1,2\n0.2,3\n", "unknown name 'x'"),
  "not_a_number": ("t,x\n0,1\n0.1,abc\n0.2,3\n", ":3: column 'x'"),
  "nan_cell": ("t,x\n0,1\n0.1,nan\n0.2,3\n", ":3: column 'x' is not finite"),
  "inf_cell": ("t,x\n0,1\n0.1,inf\n0.2,3\n", ":3: column 'x' is not finite"),
  "ragged_row": ("t,x\n0,1\n0.1,2,3\n0.2,3\n", ":3: 3 values"),
  "short_row": ("t,x\n0,1\n0.1\n0.2,3\n", ":3: 1 values"),
  "duplicate_header": ("t,x,x\n0,1,1\n0.1,2,2\n0.2,3,3\n", ":1: duplicate column name 'x'"),
  "blank_header": ("t,,x\n0,1,1\n0.1,2,2\n0.2,3,3\n", ":1: column 2 of the header has no name"),
  "uneven_time": ("t,x\n0,1\n0.1,2\n0.5,3\n", "not evenly spaced"),
  "time_backwards": ("t,x\n0.2,1\n0.1,2\n0,3\n", "does not increase"),
  "too_short": ("t,x\n0,1\n0.1,2\n", "2 samples, but the formula needs 3"),
  "quote_unclosed": ('t,x\n0,"1\n0.1,2\n', "csv"),
}
for name, (text, needle) in csvs.items():
    (B / "csv" / f"{name}.csv").write_text(text)
    spec = {"missing_py": "traces_ok/p.stl", "uneven_time": "traces_ok/g_seconds.stl",
            "time_backwards": "traces_ok/g_seconds.stl"}.get(name, "traces_ok/g.stl")
    case(f"csv-{name}", ["monitor", spec, f"csv/{name}.csv"], [f"csv/{name}.csv" if name != "missing_x" else "traces_ok/g.stl", needle])
(B / "csv" / "latin1.csv").write_bytes("t,x,caf\xe9\n0,1,1\n0.1,2,2\n0.2,3,3\n".encode("latin-1"))
case("csv-latin1", ["monitor", "traces_ok/g.stl", "csv/latin1.csv"], ["csv/latin1.csv", "not UTF-8", "byte offset 7"])
(B / "csv" / "binary.csv").write_bytes(bytes(range(256)) * 4)
case("csv-binary", ["monitor", "traces_ok/g.stl", "csv/binary.csv"], ["csv/binary.csv"])
(B / "csv" / "zero_div.csv").write_text("t,x,y\n0,0,0\n0.1,1,1\n")
case("csv-nan-robustness", ["monitor", "traces_ok/ratio.stl", "csv/zero_div.csv"], ["csv/zero_div.csv", "NaN"])
(B / "csv" / "negative_base.csv").write_text("t,x\n0,-1\n0.1,1\n")
case("csv-negative-power", ["monitor", "traces_ok/pow.stl", "csv/negative_base.csv"], ["csv/negative_base.csv", "NaN"])
case("csv-missing-file", ["monitor", "traces_ok/g.stl", "csv/nope.csv"], ["csv/nope.csv", "no such file"])
case("csv-directory", ["monitor", "traces_ok/g.stl", "csv"], ["csv", "directory"])
# the BOM case is *good* input now: the time column is found, the value is right
(B / "csv" / "bom.csv").write_bytes(b"\xef\xbb\xbft,x\r\n0,0.5\r\n0.1,0.7\r\n0.2,0.9\r\n")
case("csv-bom-is-fine", ["monitor", "traces_ok/g.stl", "csv/bom.csv", "--json"], ['"robustness": 0.0', '"satisfied": true'], exit=(0,))
# an uneven time column gives no dt, which a spec in steps does not need
case("csv-uneven-time-steps-is-fine", ["monitor", "traces_ok/g.stl", "csv/uneven_time.csv", "--json"], ['"robustness": 0.5'], exit=(0,))
case("robustness-zero-verdict", ["monitor", "traces_ok/g.stl", "traces_ok/ok.csv"], ["yes", "robustness 0"], exit=(0,))
# spec problems under monitor
case("monitor-binary-spec", ["monitor", "specs/binary.stl", "traces_ok/ok.csv"], ["specs/binary.stl", "not UTF-8", "byte offset"], subprocess=True)
case("monitor-latin1-spec", ["monitor", "specs/latin1.stl", "traces_ok/ok.csv"], ["specs/latin1.stl", "not UTF-8"])
case("monitor-missing-spec", ["monitor", "nope.stl", "traces_ok/ok.csv"], ["nope.stl", "no such spec file"])
case("monitor-spec-directory", ["monitor", "specs", "traces_ok/ok.csv"], ["specs", "directory"])
case("monitor-sound-long-window", ["monitor", "traces_ok/long.stl", "LONG_CSV", "--semantics", "sound"], ["traces_ok/long.stl", "GB", "classical"], make="long_csv")
case("monitor-sound-long-until", ["monitor", "traces_ok/long_until.stl", "LONG_CSV", "--semantics", "sound"], ["traces_ok/long_until.stl", "GB"], make="long_csv")
# options of monitor and check
for opt, val, needle in [("--nu", "0", "nu"), ("--nu", "-5", "nu"), ("--nu", "nan", "nu"), ("--nu", "inf", "nu"),
                         ("--temperature", "0", "temperature"), ("--temperature", "-1", "temperature"),
                         ("--temperature", "nan", "temperature"), ("--dt", "0", "dt"), ("--dt", "nan", "dt"),
                         ("--dt", "-0.1", "dt"), ("--dt", "inf", "dt")]:
    sem = ["--semantics", "lse"] if opt == "--temperature" else (["--semantics", "sound"] if opt == "--nu" else [])
    case(f"monitor{opt}={val}", ["monitor", "traces_ok/g.stl", "traces_ok/ok.csv", opt, val, *sem], [opt if opt != "--dt" else "dt", needle])
case("check--dt=0", ["check", "traces_ok/g.stl", "--dt", "0"], ["traces_ok/g.stl", "dt"])
case("check--dt=nan", ["check", "traces_ok/g.stl", "--dt", "nan"], ["traces_ok/g.stl", "dt"])
case("monitor-bad-semantics", ["monitor", "traces_ok/g.stl", "traces_ok/ok.csv", "--semantics", "fuzzy"], ["fuzzy"], exit=(2,))
case("check-1MB-spec", ["check", "BIG_SPEC_1MB"], ["big_1MB.stl", "characters long"], make="big_spec")
case("check-10MB-spec", ["check", "BIG_SPEC_10MB"], ["big_10MB.stl", "larger than"], make="big_spec")
case("check-no-such-robot", ["check", "traces_ok/g.stl", "--robot", "no_such_robot"], ["no_such_robot"])
case("check-missing-spec", ["check", "nope.stl"], ["nope.stl", "no such spec file"], subprocess=True)

# ------------------------------------------------------------------ descriptors
base = (B.parents[1] / "stlctl" / "resources" / "robots" / "unicycle.yaml").read_text()
def robot(name, text, key, needle="", spec="traces_ok/p.stl"):
    (B / "robots" / f"{name}.yaml").write_bytes(text if isinstance(text, bytes) else text.encode())
    case(f"robot-{name}", ["check", spec, "--robot", f"robots/{name}.yaml"], [f"robots/{name}.yaml", key] + ([needle] if needle else []))
robot("dt_nan", base.replace('dt: "1/3"', "dt: .nan"), "dt")
robot("dt_inf", base.replace('dt: "1/3"', "dt: .inf"), "dt")
robot("dt_zero", base.replace('dt: "1/3"', "dt: 0"), "dt")
robot("dt_negative", base.replace('dt: "1/3"', "dt: -0.1"), "dt")
robot("dt_text", base.replace('dt: "1/3"', "dt: fast"), "dt")
robot("dt_missing", base.replace('dt: "1/3"\n', ""), "dt")
robot("run_steps_text", base.replace("run_steps: 30", 'run_steps: "x"'), "run_steps")
robot("run_steps_negative", base.replace("run_steps: 30", "run_steps: -3"), "run_steps")
robot("substeps_huge", base.replace("substeps: 40 ", "substeps: 1e12 "), "substeps")
robot("substeps_int_huge", base.replace("substeps: 40 ", "substeps: 1000000000000 "), "substeps", "10000")
robot("substeps_zero", base.replace("substeps: 40 ", "substeps: 0 "), "substeps")
robot("substeps_text", base.replace("substeps: 40 ", "substeps: many "), "substeps")
robot("control_nan", base.replace("v:     {low: 0.0, high: 0.75}", "v:     {low: .nan, high: 0.75}"), "v")
robot("control_inf", base.replace("v:     {low: 0.0, high: 0.75}", "v:     {low: 0.0, high: .inf}"), "v")
robot("control_reversed", base.replace("v:     {low: 0.0, high: 0.75}", "v:     {low: 1.0, high: 0.75}"), "v")
robot("control_text", base.replace("v:     {low: 0.0, high: 0.75}", "v:     {low: slow, high: 0.75}"), "v")
robot("init_empty", base.replace("init:\n  robots:\n    - {region: start, heading_deg: [-45, 45]}", "init: {}"), "init")
robot("init_missing", base.replace("init:\n  robots:\n    - {region: start, heading_deg: [-45, 45]}", ""), "init")
robot("latin1", (base.replace("north, metres.", "north, m\xe8tres.")).encode("latin-1"), "UTF-8")
robot("yaml_syntax", base.replace("state: [px, py, s, c]", "state: [px, py, s, c"), "")
robot("python_tag", base.replace("name: unicycle", "name: !!python/object/apply:os.system ['echo pwned']"), "")
robot("not_a_mapping", "- just\n- a list\n", "")
robot("empty_file", "", "")
robot("unknown_system", base.replace("system: fleet", "system: warp_drive"), "system")
robot("state_not_list", base.replace("state: [px, py, s, c]", "state: px"), "state")
robot("signal_unknown_state", base.replace("p: {state: [px, py]}", "p: {state: [px, pz]}"), "p")
robot("region_nan", base.replace("obs:   {center: [2.5, 1.5], radius: 0.5}", "obs:   {center: [2.5, .nan], radius: 0.5}"), "obs")
robot("arena_inf", base.replace("arena: {lo: [0.0, 0.0], hi: [5.0, 3.0]}", "arena: {lo: [0.0, 0.0], hi: [.inf, 3.0]}"), "arena")
robot("binary", bytes(range(256)) * 4, "")
robot("dup_key", base + 'dt: "1/2"\n', "dt", "given twice")
robot("dup_control", base.replace("  v:     {low: 0.0, high: 0.75}", "  v:     {low: 0.0, high: 0.75}\n  v:     {low: 0.0, high: 0.5}"), "controls.v", "given twice")
robot("alias_recursive", base.replace("params:\n  n_robots: 1", "params: &a {n_robots: 1, again: *a}"), "params.again", "recursive")
robot("alias_bomb", base.replace("params:\n  n_robots: 1", "params:\n  n_robots: 1\n  a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1]\n" + "".join(f"  a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]\n" for i in range(1, 30))), "params")
robot("name_list", base.replace("name: unicycle", "name: [uni, cycle]"), "name", "expected a text")
robot("structure_unknown", base.replace("structure: {sincos: [[2, 3]]}", "structure: {cossin: [[2, 3]]}"), "structure.cossin")
robot("signal_name_number", base.replace("p: {state: [px, py]}", "7: {state: [px, py]}"), "signals.7", "not a name")
robot("start_region_list", base.replace("{region: start,", "{region: [start],"), "init.robots[0].region")
robot("min_separation_huge", base.replace("    - {region: start, heading_deg: [-45, 45]}", "    - {region: start, heading_deg: [-45, 45]}\n  min_separation: 1000.0").replace("n_robots: 1", "n_robots: 2").replace("state: [px, py, s, c]", "state: [px, py, s, c, px2, py2, s2, c2]").replace("  omega: {", "  v2: {low: 0.0, high: 0.75}\n  omega2: {low: -1.5, high: 1.5}\n  omega: {").replace("    - {region: start, heading_deg: [-45, 45]}\n", "    - {region: start, heading_deg: [-45, 45]}\n" * 2, 1), "init.min_separation", "cannot place 2 robots 1000.0 m apart")
pm = (B.parents[1] / "stlctl" / "resources" / "robots" / "point_mass.yaml").read_text()
robot("point_mass_init_empty", pm.replace("init:\n  low:  [-1.6, -0.4, 0.0, 0.0]\n  high: [-1.2,  0.4, 0.0, 0.0]", "init: {}"), "init", "expected {low")
arm = (B.parents[1] / "stlctl" / "resources" / "robots" / "panda.yaml").read_text()
robot("arm_camera_text", arm.replace("distance: 1.7", "distance: far"), "scene.camera.distance")
robot("arm_collide_text", arm.replace("size: [1.1, 1.2, 0.04]}", "size: [1.1, 1.2, 0.04], collide: maybe}"), "scene.boxes[0].collide")
robot("arm_offset_number", arm.replace("link: panda_grasptarget}", "link: panda_grasptarget, offset: 0.1}"), "signals.p", "offset: expected a list of 3 numbers")
robot("arm_hold_outside_limits", arm.replace("panda_finger_joint1: 0.02", "panda_finger_joint1: 0.5"), "params.hold.panda_finger_joint1", "outside")
(B / "robots" / "urdf").mkdir(exist_ok=True)  # URDF files PyBullet refuses (or reads otherwise) at the first run
LINK = '<link name="{}"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>'
JOINT = '<joint name="{}" type="revolute"><parent link="{}"/><child link="{}"/><axis xyz="0 0 1"/>{}</joint>'
LIMIT = '<limit lower="-2" upper="2" effort="5" velocity="1"/>'
urdfs = {"limit_text": (["base", "a"], [("j1", "base", "a", LIMIT.replace('"-2"', '"minus"'))], "not a number"),
         "ghost_link": (["base", "a"], [("j1", "ghost", "a", LIMIT)], "'ghost'"),
         "link_twice": (["base", "a", "a"], [("j1", "base", "a", LIMIT)], "defined twice"),
         "no_limit": (["base", "a"], [("j1", "base", "a", "")], "needs <limit"),
         "no_joint": (["base"], [], "no movable joint")}
texts = {name: f'<robot name="{name}">' + "".join(LINK.format(n) for n in links) + "".join(JOINT.format(*j) for j in joints) + "</robot>\n" for name, (links, joints, _) in urdfs.items()}
good = texts["limit_text"].replace('"minus"', '"-2"')  # values PyBullet would turn into NaN states, a crash or a SystemError:
for name, text, needle in [("mass_negative", good.replace('<mass value="1"/>', '<mass value="-1"/>', 1), "must be >= 0"),
                           ("inertia_nan", good.replace('ixx="0.01"', 'ixx="nan"', 1), "finite numbers"),
                           ("origin_inf", good.replace('<axis xyz="0 0 1"/>', '<origin xyz="0 inf 0"/><axis xyz="0 0 1"/>'), "finite numbers"),
                           ("joint_unnamed", good.replace('<joint name="j1"', '<joint name=""'), "without a name")]:
    texts[name], urdfs[name] = text, ([], [], needle)
for name, (_, _, needle) in urdfs.items():
    (B / "robots" / "urdf" / f"{name}.urdf").write_text(texts[name])
    robot(f"urdf_{name}", f"system: urdf\nurdf: urdf/{name}.urdf\ndt: 0.1\nstate: [q, dq]\ncontrols: {{tau: {{low: -1, high: 1}}}}\ninit: {{low: [0, 0], high: [0.1, 0]}}\nsignals:\n  p: {{map: link_position, link: a}}\n", "urdf", needle)
case("robot-directory", ["check", "traces_ok/p.stl", "--robot", "robots"], ["robots", "directory"])
case("robot-traversal-name", ["check", "traces_ok/p.stl", "--robot", "../../../etc/passwd"], ["passwd"])

# ------------------------------------------------------------------ run directories (built from a finished run)
runs = [
  ("state_list", "state.json", "[]", "state.json"),
  ("state_object", "state.json", "{}", "state.json"),
  ("state_garbage", "state.json", "{not json", "state.json"),
  ("state_missing", "state.json", None, "state.json"),
  ("config_garbage", "config.yaml", "train: [unclosed", "config.yaml"),
  ("config_version", "config.yaml", "format_version: 99\n", "format"),
  ("spec_missing", "spec.stl", None, "spec.stl"),
  ("spec_binary", "spec.stl", "BINARY", "spec.stl"),
  ("robot_missing", "robot.yaml", None, "robot.yaml"),
  ("npz_truncated", "data/run-00000.npz", "TRUNCATE", "run-00000.npz"),
  ("npz_garbage", "data/run-00001.npz", "this is not a zip file", "run-00001.npz"),
  ("policy_garbage", "cycles/001/policy.pt", "not a checkpoint", "policy.pt"),
  ("model_truncated", "cycles/001/model.pt", "TRUNCATE", "model.pt"),
  ("metrics_symlink", "metrics.jsonl", "SYMLINK", "metrics.jsonl"),
  ("cycle_symlink", "cycles/002", "SYMLINK", "002"),
]
for name, path, content, needle in runs:
    for cmd in (["train", "--resume", "RUN", "--cycles", "2"],):
        case(f"run-{name}", [*cmd], ["RUN", needle], run={"path": path, "content": content})
case("run-eval-state_list", ["eval", "RUN"], ["RUN", "state.json"], run={"path": "state.json", "content": "[]"})
case("run-report-npz_truncated", ["report", "RUN"], ["RUN"], exit=(0, 1), run={"path": "data/run-00000.npz", "content": "TRUNCATE"})
case("run-eval-policy_garbage", ["eval", "RUN"], ["policy.pt"], run={"path": "cycles/001/policy.pt", "content": "not a checkpoint"})
case("run-eval-policy_pickle", ["eval", "RUN"], ["policy.pt", "not written by stlctl"], absent=["weights_only"],
     run={"path": "cycles/001/policy.pt", "content": "PICKLE"})
case("run-resume-model_pickle", ["train", "--resume", "RUN", "--cycles", "2"], ["model.pt", "not written by stlctl"],
     absent=["weights_only"], run={"path": "cycles/001/model.pt", "content": "PICKLE"})
case("run-not-a-run", ["train", "--resume", "csv"], ["csv", "incomplete"])
case("run-nonexistent", ["train", "--resume", "no_such_run"], ["no_such_run"])
case("run-eval-nonexistent", ["eval", "no_such_run"], ["no_such_run"])
case("run-a-file", ["eval", "traces_ok/ok.csv"], ["traces_ok/ok.csv"])
# ------------------------------------------------------------------ options of training commands
for opt, needle in [("cbf.solver_options=[[verbose,maybe]]", "cbf.solver_options"), ("cycles=0", "cycles"),
                    ("cycles=-1", "cycles"), ("no_such_key=1", "no_such_key"), ("model.lr=abc", "model.lr"),
                    ("model.lr=nan", "model.lr"), ("model.lr=-1", "model.lr"), ("eval_episodes=0", "eval_episodes"),
                    ("improve.n_rollouts=0", "improve.n_rollouts"), ("seed=1.5", "seed"), ("model.hidden=[0]", "model.hidden"),
                    ("cbf.solver_options=3", "cbf.solver_options"), ("noequals", "noequals")]:
    case(f"train--set {opt}", ["train", "traces_ok/p.stl", "--robot", "unicycle", "--run", "RUNS/new", *([] if opt.startswith("cycles") else ["--cycles", "1"]), *TINY, "--set", opt], [needle])
case("train-seed-text", ["train", "traces_ok/p.stl", "--robot", "unicycle", "--seed", "x"], ["seed"], exit=(2,))
case("train-seed-negative", ["train", "traces_ok/p.stl", "--robot", "unicycle", "--run", "RUNS/new", *TINY, "--seed", "-1"], ["seed"])
case("train-preset-unknown", ["train", "traces_ok/p.stl", "--robot", "unicycle", "--run", "RUNS/new", "--preset", "no_such_preset"], ["no_such_preset"])
case("train-preset-missing-file", ["train", "traces_ok/p.stl", "--robot", "unicycle", "--run", "RUNS/new", "--preset", "missing.yaml"], ["missing.yaml"])
case("train-cycles-zero", ["train", "traces_ok/p.stl", "--robot", "unicycle", "--run", "RUNS/new", *TINY, "--cycles", "0"], ["cycles"])
case("train-resume-with-seed", ["train", "--resume", "RUN", "--seed", "3"], ["--seed"], run={"path": None, "content": None})
case("eval-episodes-zero", ["eval", "RUN", "--episodes", "0"], ["episodes"], run={"path": None, "content": None})
case("eval-episodes-negative", ["eval", "RUN", "--episodes", "-3"], ["episodes"], run={"path": None, "content": None})
case("eval-workers-negative", ["eval", "RUN", "--workers", "-1"], ["workers"], run={"path": None, "content": None})
case("eval-cycle-missing", ["eval", "RUN", "--cycle", "7"], ["7"], run={"path": None, "content": None})
case("settings-bad-set", ["settings", "--set", "cbf.solver_options=[[verbose,maybe]]"], ["cbf.solver_options"])
case("settings-bad-robot", ["settings", "--robot", "robots/dt_nan.yaml"], ["robots/dt_nan.yaml", "dt"])
(B / "cases.yaml").write_text("# Generated list of bad inputs; see test_bad_inputs.py for the fields.\n" + yaml.safe_dump(cases, sort_keys=False, width=200))
print(f"{len(list(D.iterdir()))} spec files, {len(cases)} cases")
