#!/usr/bin/env python3
"""Bench: building a MuJoCo model of a terrain through ``terraingen.mujoco`` (MjSpec, no file)
against loading the crate's MJCF export of the same terrain with ``MjModel.from_xml_path``.

Prints the median of ``--repeat`` runs of each path and their ratio (measured in the same run,
so machine load cancels out as far as it can). The MJCF path's time excludes writing the file;
the spec path's time includes everything from ``terrain.solids()`` to the compiled model.

    python examples/bench_mujoco_spec.py --grid 20x20 --repeat 5
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path


def main() -> None:
    import mujoco

    import terraingen
    import terraingen.mujoco as tg_mujoco

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--grid", default="20x20")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    w, h = (int(v) for v in args.grid.split("x"))
    terrain = terraingen.generate(seed=args.seed, grid=(w, h))
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "terrain.xml"
        terrain.save(str(path))
        spec_times, xml_times = [], []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            a = tg_mujoco.to_model(terrain)
            t1 = time.perf_counter()
            b = mujoco.MjModel.from_xml_path(str(path))
            t2 = time.perf_counter()
            spec_times.append(t1 - t0)
            xml_times.append(t2 - t1)
    assert a.ngeom == b.ngeom
    s, x = statistics.median(spec_times), statistics.median(xml_times)
    print(f"grid {w}x{h}, {a.ngeom} geoms ({a.nmesh} meshes, {a.nhfield} hfields): "
          f"add_to_spec + compile {s * 1e3:.1f} ms, from_xml_path {x * 1e3:.1f} ms, "
          f"ratio {s / x:.2f}")


if __name__ == "__main__":
    main()
