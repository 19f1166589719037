"""Wall time of a fresh ``toponav demo`` process (numba compile cache included)."""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from collections.abc import Callable

from toponav.eval.perf._harness import Profile, Result, absolute

DEMO_GOAL_S = 60.0


def run(profile: Profile, progress: Callable[[str], None] = lambda s: None) -> list[Result]:
    if not profile.demo:
        return [
            absolute(
                "toponav demo wall time",
                "s",
                None,
                f"<= {DEMO_GOAL_S:g} s, exit code 0",
                None,
                note=f"skipped in the {profile.name} profile",
            )
        ]
    progress("demo: toponav demo")
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        proc = subprocess.run(
            [sys.executable, "-m", "toponav", "demo", "--out", d], capture_output=True, text=True, check=False
        )
        wall = time.perf_counter() - t0
    ok = proc.returncode == 0  # 1: a task failed, 2: an error; either fails the goal
    note = f"exit code {proc.returncode}" + ("" if ok else " (the demo did not succeed)")
    goal = f"<= {DEMO_GOAL_S:g} s, exit code 0"
    return [absolute("toponav demo wall time", "s", wall, goal, ok and wall <= DEMO_GOAL_S, note)]
