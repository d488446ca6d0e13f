"""The run store: runs committed as they complete, resumable after kill -9, listable and replayable."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from doe.executors import ProcessExecutor, SerialExecutor
from doe.factors import Factor
from doe.pipeline import calibrate
from doe.runner import run_table
from doe.runstore import RunStore, run_key
from doe.synthetic import PolynomialLaw

TOTAL_RUNS = 12 + 5 + 17 + 3  # screening, ascent, Box–Behnken, verification
CALIBRATION = "kill-test"


def make_law():
    fs = [Factor("mu_s", 0.4, 0.8), Factor("mu_r", 0.01, 0.09), Factor("e_pp", 0.3, 0.5),
          Factor("mu_s_wall", 0.4, 0.7), Factor("mu_r_wall", 0.01, 0.05), Factor("e_pw", 0.35, 0.5)]
    law = PolynomialLaw.from_mapping(fs, {"Intercept": 30.0, "mu_s": 3.0, "e_pp": -1.5, "mu_r_wall": 2.0,
                                          "mu_s^2": -0.8, "mu_s:mu_r_wall": 0.3}, noise_sd=0.1, response="angle_deg")
    return fs, law


def run_calibration(store, simulate):
    fs, _ = make_law()
    return calibrate(fs, simulate, target=31.5, seed=5, calibration=CALIBRATION, store=store,
                     executor=SerialExecutor())


class Counting:
    def __init__(self, law):
        self.law, self.calls = law, 0

    def __call__(self, runs):
        self.calls += 1
        return self.law(runs)


CHILD = r'''
import sys, time
from pathlib import Path
sys.path.insert(0, sys.argv[4])
from test_doe_runstore import make_law, run_calibration
from doe.runstore import RunStore

store_path, hold_after, ready = sys.argv[1], int(sys.argv[2]), Path(sys.argv[3])
_, law = make_law()
calls = 0
def simulate(runs):
    # after `hold_after` completed runs, stall inside the next one until the parent kills us
    global calls
    if calls == hold_after:
        ready.write_text("holding")
        time.sleep(120)
    calls += 1
    return law(runs)
run_calibration(RunStore(store_path), simulate)
print("finished")
'''


def test_kill_9_mid_calibration_resumes_to_the_uninterrupted_result(tmp_path):
    store_path, ready, hold_after = tmp_path / "runs.sqlite", tmp_path / "ready", 20
    child = subprocess.Popen([sys.executable, "-c", CHILD, str(store_path), str(hold_after), str(ready),
                              str(Path(__file__).parent)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        while not ready.exists():
            if child.poll() is not None or time.monotonic() > deadline:
                raise AssertionError(f"child never reached the hold point: {child.communicate()}")
            time.sleep(0.05)
        os.kill(child.pid, signal.SIGKILL)
        assert child.wait(timeout=30) == -signal.SIGKILL
    finally:
        if child.poll() is None:
            child.kill()
    with RunStore(store_path) as store:
        assert store.count() == hold_after  # every completed run survived the kill
        _, law = make_law()
        counting = Counting(law)
        resumed = run_calibration(store, counting)
        assert counting.calls == TOTAL_RUNS - hold_after  # nothing recomputed
        assert store.count() == TOTAL_RUNS
    with RunStore(tmp_path / "fresh.sqlite") as fresh:
        _, law = make_law()
        reference = run_calibration(fresh, law)
    for a, b in [(resumed.screening.effects, reference.screening.effects),
                 (resumed.ascent.path, reference.ascent.path),
                 (resumed.surface.runs, reference.surface.runs),
                 (resumed.surface.anova, reference.surface.anova),
                 (resumed.optimum.chosen, reference.optimum.chosen),
                 (resumed.verification.summary, reference.verification.summary)]:
        pd.testing.assert_frame_equal(a, b)


def test_a_finished_calibration_lists_and_replays_without_simulating(tmp_path):
    _, law = make_law()
    with RunStore(tmp_path / "runs.sqlite", version="test-version") as store:
        first = run_calibration(store, law)

        def refuse(runs):
            raise AssertionError("a replay must not simulate")

        replay = run_calibration(store, refuse)
        pd.testing.assert_frame_equal(replay.surface.reduced_coefficients, first.surface.reduced_coefficients)
        cal = store.calibrations().set_index("calibration")
        assert cal.loc[CALIBRATION, "runs"] == TOTAL_RUNS
        assert "surface_anova" in store.table_names(CALIBRATION)
        pd.testing.assert_frame_equal(store.table(CALIBRATION, "surface_anova"), first.surface.anova)
        runs = store.runs(CALIBRATION + "/screening")
        assert len(runs) == 12 and set(runs["code_version"]) == {"test-version"}
        assert {"mu_s", "seed", "angle_deg", "started_at", "finished_at"} <= set(runs.columns)


def test_run_keys_depend_on_stage_inputs_and_seed_only():
    k = run_key("cal/screening", {"a": 0.1 + 0.2, "b": 1.0}, 7)
    assert k == run_key("cal/screening", {"b": 1.0, "a": 0.3}, 7)
    assert k != run_key("cal/screening", {"a": 0.3, "b": 1.0}, 8)
    assert k != run_key("cal/surface", {"a": 0.3, "b": 1.0}, 7)


def test_store_refuses_a_missing_folder(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        RunStore(tmp_path / "nope" / "runs.sqlite")


class FailsAtSeed:
    """The law, except that the run with `seed` is refused the way a rig refuses bad input."""

    def __init__(self, law, seed):
        self.law, self.seed = law, seed

    def __call__(self, runs):
        if int(runs["seed"].iloc[0]) == self.seed:
            raise ValueError("the particles need 440 mm above 2 mm but the fill region ends at 430 mm")
        return self.law(runs)


@pytest.mark.parametrize("executor", [SerialExecutor, lambda: ProcessExecutor(max_workers=2)],
                         ids=["serial", "processes"])
def test_a_failed_run_keeps_the_stages_other_runs_and_says_so(tmp_path, executor):
    fs, law = make_law()
    names = [f.name for f in fs]
    runs = pd.DataFrame([{**{f.name: 0.5 * (f.low + f.high) for f in fs}, "seed": s} for s in range(1, 7)])
    with RunStore(tmp_path / "store.sqlite") as store:
        with pytest.raises(ValueError, match="440 mm") as raised:
            run_table(runs, FailsAtSeed(law, 3), "stage", names, store, executor())
        # the runs before and after the failed one (in any finishing order) are all in the store
        assert store.count() == 5
        assert raised.value.__notes__ == ["stage: run 3 of 6 failed; 5 finished and are stored in the run "
                                          "store: a rerun reuses them"]
        counting = Counting(law)
        out = run_table(runs, counting, "stage", names, store, SerialExecutor())
        assert counting.calls == 1 and store.count() == 6 and out["angle_deg"].notna().all()
