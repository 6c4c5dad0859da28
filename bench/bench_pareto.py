"""Pareto trade-off: path length against margins, per objective (issue 11, part 3).

AFG-RRT* (first-solution mode, default parameters, cost-aware shortcut + path optimizer) under
`length`, `capacity`, `dexterity` and `combined` at several margin/length weights
(``optimize_length_weight`` w), seeds 1..N, on each scenario. Every smoothed path is measured
the same way, independently of the planner: resampled at 1 cm (tests/unit/planner/path_recheck's
own interpolation), γC normalized by the paper's 2·r·t̄ in the full 6-D wrench space
(``robot.margins``), γD, γ = γC + γD (time limit 120 s, so that a busy machine does not turn
into failures); min γC over the interior 10–90 % of arc length; length;
CPU and wall time end to end; and a dense re-check at 5 mm (``Scene.state_valid`` and γC ≥ 0 on
every sample; the brute-force oracle runs in bench_table2 and the unit tests).

    python bench/bench_pareto.py [--runs N] [--scenarios a,b] [--workers W] [--quick]

Writes bench/results/pareto.{json,md,png} (``--quick``: 3 seeds, pareto_quick.*).
"""
from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
for sub in ("src/cdpr_model", "src/cdpr_planner", "tests/unit/planner"):
    if str(REPO / sub) not in sys.path:
        sys.path.insert(0, str(REPO / sub))

#: (label, objective, config changes)
VARIANTS = (
    ("length", "length", {}),
    ("capacity", "capacity", {}),
    ("dexterity", "dexterity", {}),
    ("combined w=0", "combined", {"optimize_length_weight": 0.0}),
    ("combined w=0.1 (default)", "combined", {}),
    ("combined w=0.5", "combined", {"optimize_length_weight": 0.5}),
    ("combined, no optimizer", "combined", {"optimize": False}),
)
_STATE: dict = {}


def _init(scenario: str) -> None:
    from cdpr_model import RobotModel
    from cdpr_model.scene import Scene
    robot = RobotModel.default()
    _STATE["robot"], _STATE["scene"] = robot, Scene.load(scenario, robot)


def _measure(robot, scene, path: np.ndarray) -> dict:
    from path_recheck import dense_samples
    s = dense_samples(path, 0.01)
    m = robot.margins(s)
    cap, dex = np.asarray(m.capacity, float), np.asarray(m.dexterity, float)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(s[:, :3], axis=0), axis=1))])
    inner = (arc >= 0.1 * arc[-1]) & (arc <= 0.9 * arc[-1])
    d5 = dense_samples(path, 0.005)
    ok = bool(np.all(scene.state_valid(d5)) and np.all(robot.capacity_margin(d5) >= 0.0))
    # means by arc length (platform centre, trapezoid) over the 1 cm resampling (issue 22)
    from cdpr_model.path_means import path_means
    gc, gd, gg = path_means(s, np.column_stack([cap, dex, cap + dex])).by_length
    return {"length": float(arc[-1]), "gamma_c": float(gc), "min_gamma_c_interior": float(cap[inner].min()),
            "gamma_d": float(gd), "gamma": float(gg), "recheck_ok": ok}


def _run(job: tuple[str, str, dict, int]) -> dict:
    from cdpr_planner import AfgRrtStar, PlannerConfig
    label, objective, changes, seed = job
    robot, scene = _STATE["robot"], _STATE["scene"]
    # a generous time limit: this bench measures paths, not speed, and must survive a busy machine
    planner = AfgRrtStar(robot, scene, PlannerConfig(time_limit=120.0, **changes))
    c0, t0 = time.process_time(), time.perf_counter()
    res = planner.plan(scene.start, scene.goal, seed=seed, objective=objective)
    cpu, wall = time.process_time() - c0, time.perf_counter() - t0
    out = {"variant": label, "objective": objective, "seed": seed, "success": bool(res.success),
           "message": res.message, "cpu_s": cpu, "wall_s": wall, "optimized": bool(res.stats.optimized)}
    if res.success:
        out.update(_measure(robot, scene, res.smoothed_path))
    return out


def _table(rows: list[dict], scenario: str) -> list[str]:
    lines = [f"### `{scenario}`", "",
             "| variant | success | length [m] | mean γC | min γC (10–90 %) | mean γD | mean γ | optimized | re-check | median CPU / wall [s] |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    base = [r for r in rows if r["variant"] == "length" and r["success"]]
    for label, _, _ in VARIANTS:
        rs = [r for r in rows if r["variant"] == label]
        ok = [r for r in rs if r["success"]]
        if not ok:
            lines.append(f"| {label} | 0/{len(rs)} | – | – | – | – | – | – | – | – |")
            continue

        def ms(key: str) -> str:
            v = np.array([r[key] for r in ok], float)
            return f"{v.mean():.3f} ± {v.std():.3f}"
        rel = ""
        if base and label != "length":
            lb = np.mean([r["length"] for r in base])
            cb = np.mean([r["gamma_c"] for r in base])
            rel = f" ({np.mean([r['length'] for r in ok]) / lb:.2f}×)"
            gc = f"{ms('gamma_c')} ({np.mean([r['gamma_c'] for r in ok]) / cb:.2f}×)"
        else:
            gc = ms("gamma_c")
        lines.append(f"| {label} | {len(ok)}/{len(rs)} | {ms('length')}{rel} | {gc} | {ms('min_gamma_c_interior')} | "
                     f"{ms('gamma_d')} | {ms('gamma')} | {sum(r['optimized'] for r in ok)}/{len(ok)} | "
                     f"{sum(r['recheck_ok'] for r in ok)}/{len(ok)} | "
                     f"{np.median([r['cpu_s'] for r in ok]):.2f} / {np.median([r['wall_s'] for r in ok]):.2f} |")
    return lines + [""]


def _plot(results: dict, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(results), figsize=(6 * len(results), 4.5), squeeze=False)
    for ax, (scenario, rows) in zip(axes[0], results.items()):
        for label, _, _ in VARIANTS:
            ok = [r for r in rows if r["variant"] == label and r["success"]]
            if not ok:
                continue
            x = np.array([r["length"] for r in ok])
            y = np.array([r["gamma_c"] for r in ok])
            sc = ax.scatter(x, y, s=12, alpha=0.35)
            ax.scatter([x.mean()], [y.mean()], s=90, marker="X", color=sc.get_facecolor()[0], edgecolor="k",
                       label=f"{label} (γ {np.mean([r['gamma'] for r in ok]):.3f})")
        ax.set_xlabel("path length [m]")
        ax.set_ylabel("mean γC along the path (6-D, normalized)")
        ax.set_title(scenario)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=20, help="seeds 1..N per variant and scenario")
    ap.add_argument("--scenarios", default="icra2021,narrow_passage")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--quick", action="store_true", help="3 seeds per variant")
    args = ap.parse_args()
    runs = 3 if args.quick else args.runs
    scenarios = [s for s in args.scenarios.split(",") if s]
    t0 = time.perf_counter()
    load = os.getloadavg()[0]
    results: dict[str, list[dict]] = {}
    ctx = mp.get_context("spawn")
    for scenario in scenarios:
        jobs = [(label, obj, ch, seed) for label, obj, ch in VARIANTS for seed in range(1, runs + 1)]
        with ProcessPoolExecutor(args.workers, mp_context=ctx, initializer=_init, initargs=(scenario,)) as ex:
            results[scenario] = list(ex.map(_run, jobs))
    wall = time.perf_counter() - t0
    out_dir = REPO / "bench" / "results"
    out_dir.mkdir(parents=True, exist_ok=True)
    stem = "pareto_quick" if args.quick else "pareto"
    md = [f"## Pareto: length vs margins ({runs} seeds per variant, first-solution mode, default parameters)", "",
          f"Load average {load:.1f} at the start, {args.workers} workers, bench wall time {wall:.0f} s. "
          "Means ± std over seeds; (×) relative to `length`. Measures on the smoothed path at 1 cm, "
          "γC 6-D normalized; re-check = Scene.state_valid and γC ≥ 0 at 5 mm.", ""]
    for scenario, rows in results.items():
        md += _table(rows, scenario)
    (out_dir / f"{stem}.md").write_text("\n".join(md) + "\n")
    (out_dir / f"{stem}.json").write_text(json.dumps({"runs": runs, "load_average": load, "wall_s": wall,
                                                      "results": results}, indent=1))
    _plot(results, out_dir / f"{stem}.png")
    print("\n".join(md))
    bad = [r for rows in results.values() for r in rows if r["success"] and not r["recheck_ok"]]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
