"""The order of a batch's calls (analysis.run.schedule) and the pool that serves it (drain)."""

from __future__ import annotations

import concurrent.futures as cf

import pytest

from analysis.run.pool import drain
from analysis.run.schedule import RunQueue

STEPS = {"short": 100, "long": 400}


def record(scenario, seed):
    return f"hash-{scenario}", STEPS[scenario]


def run(label, scenario):
    return {"ms_per_step": {"slow": 5.0, "fast": 1.0}[label]}


def _runs_of(pair, spec_hash):
    assert spec_hash == f"hash-{pair[0]}"
    return [(label, (label, pair[0])) for label in ("fast", "slow")]


def _queue(workers, known=None):
    return RunQueue([("short", 0), ("long", 0)], record, run, _runs_of, workers, known)


def _serve(queue):
    """Hand out and finish calls one at a time (one worker); the calls in order."""
    calls = []
    while (call := queue.take()) is not None:
        fn, args = call
        calls.append(("record" if fn is record else "run",) + args)
        queue.finished(fn, args, fn(*args))
    return calls


def test_with_known_costs_the_costliest_ready_run_goes_first():
    calls = _serve(_queue(1, {"fast": 1.0, "slow": 5.0}))
    # one worker records while no recording is in flight, so every episode first; then runs by
    # steps x ms per step: 400 x 5, 100 x 5, 400 x 1, 100 x 1
    assert calls == [("record", "short", 0), ("record", "long", 0), ("run", "slow", "long"),
                     ("run", "slow", "short"), ("run", "fast", "long"), ("run", "fast", "short")]


def test_an_unmeasured_estimator_goes_first_then_its_measured_cost_counts():
    queue = _queue(1)
    assert queue.cost("slow") == float("inf")
    calls = _serve(queue)
    # each unmeasured estimator on its longest episode, then the measured costs order the rest
    assert calls[2:4] == [("run", "fast", "long"), ("run", "slow", "long")]
    assert queue.cost("slow") == 5.0 and queue.cost("fast") == 1.0
    assert calls[4:] == [("run", "slow", "short"), ("run", "fast", "short")]


def test_half_the_workers_record_while_runs_are_ready():
    queue = _queue(4, {"fast": 1.0, "slow": 5.0})
    fn, args = queue.take()
    assert fn is record and queue.take()[0] is record  # nothing ready: every worker may record
    assert queue.take() is None  # nothing more to hand out until a call finishes
    queue.finished(record, ("long", 0), record("long", 0))
    assert queue.take()[1] == ("slow", "long")
    assert queue.spec_hashes == {("long", 0): "hash-long"}


@pytest.mark.parametrize("pool", ["inline", "threads"])
def test_drain_serves_calls_added_as_others_finish(pool):
    queue = _queue(2, {"fast": 1.0, "slow": 5.0})
    if pool == "inline":
        done = list(drain(queue, None, 1, failure=lambda fn, args, exc: ValueError("no")))
    else:
        with cf.ThreadPoolExecutor(2) as ex:
            done = list(drain(queue, ex, 2, failure=lambda fn, args, exc: ValueError("no")))
    runs = sorted(args for fn, args, _ in done if fn is run)
    assert runs == sorted((label, sc) for label in ("fast", "slow") for sc in ("short", "long"))
    assert sum(fn is record for fn, _, _ in done) == 2


def test_drain_raises_the_callers_error_for_the_first_failure():
    def boom(label, scenario):
        raise ZeroDivisionError("boom")

    queue = RunQueue([("short", 0)], record, boom, _runs_of, 1)
    failure = lambda fn, args, exc: ValueError(f"{args[0]}: {type(exc).__name__}")  # noqa: E731
    with pytest.raises(ValueError, match="fast: ZeroDivisionError"):
        list(drain(queue, None, 1, failure=failure))
