#!/usr/bin/env bash
# The wheel as a user gets it: build it, install it (NOT editable) into a fresh venv outside the
# repo, and use it from a directory that is not the repo: robots, check on a packaged spec by name,
# a tiny train, eval, python -m stlctl. Needs python3.11 (or $PY) and network access to PyPI.
set -euo pipefail
REPO="$(cd "$(dirname "$0")/.." && pwd)"
PY="${PY:-python3.11}"
command -v "$PY" >/dev/null 2>&1 || PY=python3
WORK="$(mktemp -d)"
trap 'rm -rf "$WORK"' EXIT
start=$SECONDS
step() { printf '\n== %s (%ds)\n' "$1" $((SECONDS - start)); }

step "build the wheel"
"$PY" -m venv "$WORK/build-venv"
"$WORK/build-venv/bin/python" -m pip install -q --upgrade pip
"$WORK/build-venv/bin/python" -m pip wheel -q --no-deps -w "$WORK/dist" "$REPO"
WHEEL="$(ls "$WORK"/dist/stlctl-*.whl)"
echo "$WHEEL"
# the wheel carries its data: descriptors, specs, the grammar, the export runtime
for f in stlctl/resources/robots/point_mass.yaml stlctl/resources/specs/point_mass_reach.stl \
         stlctl/resources/specs/examples/temperature.stl stlctl/spec/grammar.lark \
         stlctl/resources/presets/lean.yaml; do
  "$PY" -c "import sys, zipfile; sys.exit(0 if '$f' in zipfile.ZipFile('$WHEEL').namelist() else 1)" \
    || { echo "the wheel lacks $f"; exit 1; }
done

step "install it into a fresh venv outside the repo"
"$PY" -m venv "$WORK/venv"
V="$WORK/venv/bin"
"$V/python" -m pip install -q --upgrade pip
"$V/python" -m pip install -q "torch==2.13.0"     # first and pinned: the local CPU build, no CUDA download
"$V/python" -m pip install -q "$WHEEL"

mkdir -p "$WORK/user"
cd "$WORK/user"                                   # no ./robots, no ./specs here
"$V/python" -c "import stlctl; assert '$REPO' not in stlctl.__file__, stlctl.__file__; print(stlctl.__file__)"
export OMP_NUM_THREADS=1
step "stlctl robots"
"$V/stlctl" robots
"$V/stlctl" robots --json > robots.json
"$V/python" -c "import json; d = {r['name']: r for r in json.load(open('robots.json'))}; \
assert d['point_mass']['from'] == 'packaged' and d['point_mass']['valid'], d"
step "stlctl specs; check a packaged spec by name"
"$V/stlctl" specs | grep -q point_mass_reach
"$V/stlctl" check point_mass_reach --robot point_mass
"$V/stlctl" check point_mass_reach --robot point_mass --json > check.json
"$V/python" -c "import json; d = json.load(open('check.json')); assert d['horizon'] == 20, d"
"$V/stlctl" monitor examples/temperature "$("$V/python" -c "from stlctl.resources import find_spec; \
print(find_spec('examples/temperature').parent / 'heater_ok.csv')")" --fail-on-violation
step "stlctl presets; settings --preset lean"
"$V/stlctl" presets | grep -q lean
"$V/stlctl" settings --preset lean --changed --json > lean.json
"$V/python" -c "import json; d = {r['key']: r['value'] for r in json.load(open('lean.json'))}; \
assert list(d) == ['n_init_runs'] and d['n_init_runs'] < 100, d"
step "python -m stlctl"
"$V/python" -m stlctl --help >/dev/null
step "tiny train"
"$V/stlctl" train point_mass_reach --robot point_mass --run run --cycles 1 --seed 0 \
  --set n_init_runs=8 --set runs_per_cycle=2 --set eval_episodes=4 --set model.max_epochs=5 \
  --set policy.layers=1 --set policy.width=8 --set improve.n_rollouts=16 --set improve.max_iterations=5 \
  --set improve.min_iterations=1 --set improve.val_size=8 --set improve.val_every=1
step "eval"
"$V/stlctl" eval run --episodes 4 --json > eval.json
"$V/python" -c "import json; d = json.load(open('eval.json')); assert 'cbf' in d and 'no_cbf' in d, d; print(d['cbf'])"
step "export, and run the export with torch blocked"
"$V/stlctl" export run --out ctrl
"$V/python" - <<'PY'
import sys
sys.modules["torch"] = None                       # any import of torch fails from here on
sys.path.insert(0, "ctrl")
import numpy as np
from stlctl_controller import Controller
c = Controller.load("ctrl")
c.reset()
u = c.act(np.array([-1.4, 0.0, 0.0, 0.0]))
assert u.shape == (2,) and np.all(np.abs(u) <= 1.0), u
print("exported controller:", u, c.last_info["filtered"])
PY
step "done"
