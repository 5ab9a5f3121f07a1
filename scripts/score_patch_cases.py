#!/usr/bin/python3
"""Scores coupled runs against their monolithic references and prints one markdown table (issue 11's cases).

    /usr/bin/python3 scripts/score_patch_cases.py [--plots DIR] [--voronoi CASE ...] CASE=COUPLED_DIR,MONO_DIR ...

COUPLED_DIR is a `coupler run --output` directory (energy.csv, sem/ and dem/ with seismograms.h5), MONO_DIR a
`sem_solver --output` directory of the same mesh without the hole and the same source, run at the coupled time
step. For each receiver of the coupled run: the relative L2 misfit ||u - u_mono|| / ||u_mono|| of uz and ux over
the whole record, and the issue's target (outside the patch 1 %, 2 % for a Voronoi packing; inside the DEM 3 %);
for each run the interface drift over max |u| and the energy balance over the source work.
Needs Debian's python3-h5py, numpy and matplotlib (hence /usr/bin/python3).
"""
import argparse
import csv
import glob
import os
import sys

import h5py
import numpy as np


def read(directory):
    out = {}
    for path in sorted(glob.glob(os.path.join(directory, "**", "seismograms.h5"), recursive=True)):
        participant = os.path.basename(os.path.dirname(path))
        with h5py.File(path, "r") as f:
            for name, group in f.items():
                out[name] = {"participant": participant, "t": group["t"][()], "ux": group["ux"][()],
                             "uz": group["uz"][()], "x": float(group.attrs["x"]), "z": float(group.attrs["z"])}
    return out


def relative_l2(t, values, t_ref, reference):
    exact = np.interp(t, t_ref, reference)
    norm = np.linalg.norm(exact)
    return np.linalg.norm(values - exact) / norm if norm > 0 else float("nan")


def energy_figures(directory, max_u):
    with open(os.path.join(directory, "energy.csv")) as f:
        rows = list(csv.DictReader(f))
    drift = max(float(r["drift"]) for r in rows)
    work = max(max(abs(float(r[k])) for r in rows) for k in rows[0] if k.endswith(".source_work"))
    balance = max(abs(float(r["balance"])) for r in rows)
    return drift / max_u, balance / work


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("cases", nargs="+", metavar="CASE=COUPLED_DIR,MONO_DIR")
    parser.add_argument("--voronoi", nargs="*", default=[], help="cases with a Voronoi packing (2 %% outside)")
    parser.add_argument("--plots", help="directory for one PNG per case (coupled, monolithic, 10 x difference)")
    args = parser.parse_args()
    print("| case | receiver | where | uz | ux | target | |")
    print("|---|---|---|---|---|---|---|")
    summary = []
    all_met = True
    for item in args.cases:
        case, _, dirs = item.partition("=")
        coupled_dir, _, mono_dir = dirs.partition(",")
        if not mono_dir:
            sys.exit(f"score_patch_cases.py: expected CASE=COUPLED_DIR,MONO_DIR, got {item!r}")
        coupled, mono = read(coupled_dir), read(mono_dir)
        max_u = max(max(np.max(np.abs(r["ux"])), np.max(np.abs(r["uz"]))) for r in coupled.values())
        drift, balance = energy_figures(coupled_dir, max_u)
        rows = []
        for name, r in sorted(coupled.items(), key=lambda kv: (kv[1]["participant"] == "dem", kv[0])):
            if name not in mono:
                continue
            m = mono[name]
            uz = relative_l2(r["t"], r["uz"], m["t"], m["uz"])
            ux = relative_l2(r["t"], r["ux"], m["t"], m["ux"])
            inside = r["participant"] == "dem"
            target = 0.03 if inside else (0.02 if case in args.voronoi else 0.01)
            met = uz <= target and ux <= target
            all_met = all_met and met
            print(f"| {case} | {name} ({r['x']:g}, {r['z']:g}) | {'inside the DEM' if inside else 'outside'} | "
                  f"{100 * uz:.2f} % | {100 * ux:.2f} % | {100 * target:.0f} % | {'met' if met else 'MISSED'} |")
            rows.append((name, r, m))
        met = drift <= 1e-10 and balance <= 1e-3
        all_met = all_met and met
        summary.append(f"| {case} | {drift:.1e} | {balance:.1e} | {'met' if met else 'MISSED'} |")
        if args.plots:
            import matplotlib
            matplotlib.use("Agg")
            import matplotlib.pyplot as plt
            os.makedirs(args.plots, exist_ok=True)
            fig, axes = plt.subplots(len(rows), 2, figsize=(12, 2.2 * len(rows)), sharex=True, squeeze=False)
            for k, (name, r, m) in enumerate(rows):
                for c, component in enumerate(("uz", "ux")):
                    ax = axes[k][c]
                    ax.plot(m["t"], m[component], "k", lw=1.2, label="monolithic SEM")
                    ax.plot(r["t"], r[component], "C1", lw=0.8, label=f"coupled ({r['participant']})")
                    difference = r[component] - np.interp(r["t"], m["t"], m[component])
                    ax.plot(r["t"], 10 * difference, "C3", lw=0.7, label="10 x difference")
                    ax.set_ylabel(f"{name} {component} (m)")
                    if k == 0:
                        ax.legend(fontsize=7, loc="upper left")
            for ax in axes[-1]:
                ax.set_xlabel("t (s)")
            fig.suptitle(f"{case}: coupled against the monolithic SEM")
            fig.tight_layout()
            fig.savefig(os.path.join(args.plots, f"{case}.png"), dpi=90)
            plt.close(fig)
    print()
    print("| case | drift / max\\|u\\| | balance / source work | |")
    print("|---|---|---|---|")
    print("\n".join(summary))
    return 0 if all_met else 1


if __name__ == "__main__":
    sys.exit(main())
