"""The image-MCL bench figures open and show something, from a small results document."""

from __future__ import annotations

import numpy as np
from PIL import Image

from toponav.viz.image_mcl import plot_bench


def test_plot_bench_writes_three_figures(tmp_path):
    a = [{"experiment": "A", "world": "w", "condition": c, "descriptor": d, "top1_accuracy": v}
         for c in ("same-light", "daylight") for d, v in (("vlad", 0.9), ("c2f", 1.0))]  # fmt: skip
    d = np.linspace(0.0, 20.0, 50)
    b = [{"experiment": "B", "world": "w", "trials": 2,
          "traces": [{"distance": d.tolist(), "error": (3.0 * np.exp(-d / 3.0) + 0.1).tolist()}] * 2}]  # fmt: skip
    path = np.column_stack([np.linspace(0, 20, 30), np.full(30, 2.0)])
    c = [{"experiment": "C", "world": "w", "method": "image-mcl", "success_rate": 1.0, "tasks": 2,
          "deviation_at_turns_m_max": 0.2, "paths": [path.tolist()], "taught": path.tolist()}]  # fmt: skip
    figs = plot_bench({"results": a + b + c}, tmp_path)
    assert [f.name for f in figs] == ["image-mcl-A.png", "image-mcl-B.png", "image-mcl-C.png"]
    for f in figs:
        with Image.open(f) as im:
            arr = np.asarray(im.convert("RGB"))
        assert min(arr.shape[:2]) >= 100 and len(np.unique(arr.reshape(-1, 3), axis=0)) > 3
    assert plot_bench({"results": []}, tmp_path / "none") == []
