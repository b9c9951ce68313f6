# Fewer system runs: 40 random-control runs before the first model instead of the paper's 100, so a
# default 5-cycle run spends 120 system runs instead of 180. Measured on Baxter pick-and-place
# (seeds 0-2, docs/results.md "Fewer system runs"): every seed ends at 100% success / 0% unsafe
# with the filter, as with the default budget; cycle 1 is less safe than with 100 initial runs
# (10-21% of evaluation runs unsafe with the filter against 0-9%), so it is not the default.
# It sets n_init_runs to 40 on any robot (fire-fighting's descriptor has 50); only Baxter was measured.
description: 40 initial runs instead of 100 (a 5-cycle run spends 120 system runs, not 180)
settings:
  n_init_runs: 40
