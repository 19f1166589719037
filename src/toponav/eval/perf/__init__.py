"""The performance suite: toponav's hot paths beside the libraries a user would otherwise pick.

``toponav bench perf`` runs it. The peers (range_libc, amcl, igraph,
rustworkx, pyastar2d, ir-sim; networkx and SciPy are dependencies anyway)
come from the optional ``bench`` extra and are imported only here, only
when present: a missing peer leaves its rows with ``peer_value = None`` and
the note "peer not installed". The goals live in the rows
(:class:`Result`), never in tests.
"""

from toponav.eval.perf._harness import PEER_MISSING, PROFILES, Profile, Result
from toponav.eval.perf.suite import BENCHMARKS, PEERS, goal_summary, machine_info, results_markdown, run_suite

__all__ = [
    "BENCHMARKS",
    "PEERS",
    "PEER_MISSING",
    "PROFILES",
    "Profile",
    "Result",
    "goal_summary",
    "machine_info",
    "results_markdown",
    "run_suite",
]
