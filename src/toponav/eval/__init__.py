"""Evaluation: scenario files, the trial runner, metrics and reports."""

from toponav.eval.runner import RunResult, TrialResult, run_scenario, run_trial
from toponav.eval.scenario import Scenario, load_scenario

__all__ = ["RunResult", "Scenario", "TrialResult", "load_scenario", "run_scenario", "run_trial"]
