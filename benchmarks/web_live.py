"""Live view of ``toponav serve``: WebSocket updates per second, and how much watching slows the run.

    python benchmarks/web_live.py [--method metric] [--repeats 3] [--json OUT]

A real server (uvicorn, in a thread of this process) runs the bundled ``office-loop`` world's plan,
metric method, lobby -> office-106 (about 25 m). Figures:

- slowdown: wall time of the run at ``speed: 0`` (as fast as possible) with a WebSocket client
  receiving every frame, over the wall time of the same trial run by :func:`run_trial` without an
  observer (the same records: the observer draws no random number); median of ``--repeats``;
- updates/s: frames the client received per second of wall time, at speed-ups 1, 4, 16 and max.

The simulation steps every 0.1 s of simulated time, so at 1x it yields 10 states a second (the page
interpolates the robot's pose between frames); frames are built at most 30 times a second.
"""

from __future__ import annotations

import argparse
import json
import socket
import statistics
import threading
import time

import httpx
import uvicorn
from websockets.sync.client import connect

from toponav.eval.runner import run_trial
from toponav.web.app import create_app


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _watch(base: str, ws_base: str, body: dict, limit_s: float | None = None) -> dict:
    run = httpx.post(f"{base}/api/runs", json=body, timeout=60).raise_for_status().json()
    frames, t_first, t_last = 0, None, None
    t0 = time.perf_counter()
    with connect(f"{ws_base}{run['websocket']}", max_size=None) as ws:
        while True:
            m = json.loads(ws.recv())
            if m["type"] == "end":
                end = m
                break
            now = time.perf_counter()
            frames += 1
            t_first = t_first or now
            t_last = now
            if limit_s is not None and now - t0 > limit_s:
                ws.send(json.dumps({"stop": True}))
    rate = (frames - 1) / (t_last - t_first) if frames > 1 and t_last > t_first else 0.0
    return {"frames": frames, "updates_per_s": rate, "wall_s": end["wall_s"], "sim_s": end["sim_s"],
            "state": end["state"], "records": end["records"]}  # fmt: skip


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--method", default="metric")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()

    port = _free_port()
    app = create_app(max_runs=1)
    srv = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    th = threading.Thread(target=srv.run, daemon=True)
    th.start()
    while not srv.started:
        time.sleep(0.05)
    base, ws_base = f"http://127.0.0.1:{port}", f"ws://127.0.0.1:{port}"
    info = httpx.post(f"{base}/api/maps", data={"kind": "world", "world": "office-loop"}).raise_for_status().json()
    wp = info["world_places"]
    body = {"map": info["id"], "method": args.method, "places": {n: wp[n] for n in ("lobby", "office-106")},
            "start": "lobby", "tasks": ["office-106"], "speed": 0, "tab": "bench", "time_per_task_s": 200}  # fmt: skip

    # the same scenario, run without a server: build it once through the API's own path
    state = app.state.toponav
    from toponav.web.service import RunRequest

    req = RunRequest(map_id=info["id"], method=args.method, places=body["places"], start="lobby",
                     tasks=["office-106"], speed=0, time_per_task_s=200)  # fmt: skip
    warm = _watch(base, ws_base, body)  # compiles the kernels (numba cache)
    scenario = None
    plain, live, rates = [], [], []
    for _ in range(args.repeats):
        doc, m = state.runs.scenario_doc(req)
        if scenario is None:
            run = state.runs.start(req)
            while not run.finished:
                time.sleep(0.05)
            scenario = run.scenario
        t0 = time.perf_counter()
        res = run_trial(scenario, scenario.seeds[0])
        plain.append(time.perf_counter() - t0)
        w = _watch(base, ws_base, body)
        assert [r["time_s"] for r in w["records"]] == [r["time_s"] for r in res.records], "watching changed the run"
        live.append(w["wall_s"])
        rates.append(w["updates_per_s"])
    per_speed = {}
    for speed in (1, 4, 16):
        w = _watch(base, ws_base, {**body, "speed": speed}, limit_s=8.0)
        per_speed[f"{speed}x"] = round(w["updates_per_s"], 1)
    per_speed["max"] = round(statistics.median(rates), 1)
    out = {
        "method": args.method,
        "route": "office-loop lobby -> office-106",
        "sim_s": warm["sim_s"],
        "plain_wall_s": round(statistics.median(plain), 3),
        "watched_wall_s": round(statistics.median(live), 3),
        "slowdown": round(statistics.median(live) / statistics.median(plain) - 1.0, 3),
        "plain_wall_s_all": [round(v, 3) for v in plain],
        "watched_wall_s_all": [round(v, 3) for v in live],
        "updates_per_s": per_speed,
        "repeats": args.repeats,
    }
    print(json.dumps(out, indent=1))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    srv.should_exit = True
    th.join(timeout=10)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
