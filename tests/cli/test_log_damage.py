"""A damaged log: corruption named as such; most of it lost is an error unless --allow-partial."""

from __future__ import annotations

import gzip

import numpy as np

import toponav.cli.main as cli_main


def _log(tmp_path, n=300):
    rng = np.random.default_rng(2)
    lines = []
    for i in range(n):
        r = " ".join(f"{v:.2f}" for v in rng.uniform(0.5, 8.0, 180))
        pose = f"{0.05 * i:.6f} 0.000000 0.000000"
        lines.append(f"FLASER 180 {r} {pose} {pose} {float(i):.6f} nohost {float(i):.6f}")
    data = gzip.compress(("\n".join(lines) + "\n").encode())
    return data


def test_log_map_on_a_bit_flipped_gzip(tmp_path, capsys):
    data = _log(tmp_path)
    bad = tmp_path / "flipped.log.gz"
    for at in range(len(data) // 20, len(data) // 4):
        b = bytearray(data)
        b[at] ^= 0x10
        bad.write_bytes(bytes(b))
        for f in tmp_path.glob("m.*"):
            f.unlink()
        rc = cli_main.main(["log", "map", str(bad), "-o", str(tmp_path / "m.yaml")])
        cap = capsys.readouterr()
        if rc == 2 and "corrupt" in cap.err:
            break
    err = cap.err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and "Traceback" not in cap.err + cap.out, cap
    assert err.startswith(f"error: {bad}: gzip stream corrupt at byte") and "truncated" not in err
    assert "scans read" in err and "% of the log lost" in err and "--allow-partial" in err
    assert not (tmp_path / "m.yaml").exists()
    rc = cli_main.main(["log", "map", str(bad), "-o", str(tmp_path / "m.yaml"), "--allow-partial"])
    out = capsys.readouterr().out
    assert rc == 0 and (tmp_path / "m.yaml").is_file() and "corrupt" in out
    assert cli_main.main(["log", "info", str(bad)]) == 0  # info reports the damage, it does not refuse
    assert "gzip stream corrupt at byte" in capsys.readouterr().out
