"""ratslam2 from Python: a comparison, its results as a DataFrame, a figure, the report, a gate.

Run it from the repository root (a few seconds: two estimators on the small `tiny` scenario):

    python docs/api_example.py [OUT]

It writes under OUT (default results/api-example). The test suite runs it
(tests/analysis/test_api.py).
"""

import sys
from pathlib import Path

from analysis import api
from analysis.gate.regress import write_baseline

out = Path(sys.argv[1] if len(sys.argv) > 1 else "results/api-example")

# 1. Run a comparison (finished runs are kept: a second call resumes).
runs = api.compare(scenarios=["tiny"], estimators=["odometry", "ekf:map"], seeds=2,
                   out=out / "compare")
print(runs.groupby("estimator")["ate_m"].mean().round(3).to_string())

# 2. Load a results folder as a pandas DataFrame (one row per run, the columns of runs.csv).
table = api.load_results(out / "compare")
assert len(table) == 4

# 3. Draw a figure of the report (a matplotlib Figure) and save it.
fig = api.draw(out / "compare", "errors", scenario="tiny")
fig.savefig(out / "tiny-errors.png", dpi=80)

# 4. The HTML and Markdown report.
pages = api.report(out / "compare")
print("report:", pages["html"])

# 5. A regression gate: a baseline written from these runs, then the same runs checked against it.
write_baseline(table, out / "baseline.csv")
result = api.gate(out / "compare", out / "baseline.csv")
print("gate passed:", result.passed, f"({len(result.checks)} checks)")
assert result.passed
