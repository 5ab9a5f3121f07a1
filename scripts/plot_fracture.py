#!/usr/bin/env python3
"""Draws a coupled fracture run against its all-DEM reference (scripts/run_fracture_coupled.sh).

Panels: the broken links of both runs (midpoints, coloured by the time they broke) with the patch's outline;
the seismograms at the SEM's receivers (coupled, all-DEM); the coupled run's energy terms. Prints the number of
broken links in each run and in one only, and the relative L2 misfit at each receiver (ux vanishes on the
source's vertical: its misfit there is noise over noise).

    /usr/bin/python3 scripts/plot_fracture.py --coupled results/fracture_coupled/coupled \
        --reference results/fracture_coupled/all_dem --output results/fracture_coupled/fracture.png
"""
import argparse
import csv
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return {}
    return {key: np.array([float(r[key]) for r in rows]) for key in rows[0]}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--coupled", required=True, help="the coupled run's output folder (coupler run --output)")
    parser.add_argument("--reference", required=True, help="the all-DEM run's output folder (dem_solver --output)")
    parser.add_argument("--output", required=True, help="the PNG to write")
    args = parser.parse_args()

    ref_breaks = read_csv(os.path.join(args.reference, "broken_links.csv"))
    cpl_breaks = read_csv(os.path.join(args.coupled, "dem", "broken_links.csv"))
    key = lambda b: set(zip(np.round(b.get("x", []), 6), np.round(b.get("z", []), 6)))  # noqa: E731
    a, b = key(ref_breaks), key(cpl_breaks)
    print(f"broken links: all-DEM {len(a)}, coupled {len(b)}, in one run only {len(a ^ b)}")

    receivers = sorted(f[:-4] for f in os.listdir(os.path.join(args.coupled, "sem", "receivers")) if f.endswith(".csv"))
    fig = plt.figure(figsize=(14, 9))
    grid = fig.add_gridspec(len(receivers), 3)
    ax = fig.add_subplot(grid[:, 0])
    for breaks, label, marker in ((ref_breaks, "all-DEM", "o"), (cpl_breaks, "coupled", "x")):
        if breaks:
            sc = ax.scatter(breaks["x"], breaks["z"], c=breaks["time"], s=14, marker=marker, label=label, cmap="viridis")
    if cpl_breaks:
        fig.colorbar(sc, ax=ax, label="time of failure (s)", orientation="horizontal", shrink=0.8)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    ax.set_title(f"broken links: all-DEM {len(a)}, coupled {len(b)},\nin one run only {len(a ^ b)}", fontsize=9)
    ax.legend(loc="upper right")

    for k, name in enumerate(receivers):
        c = read_csv(os.path.join(args.coupled, "sem", "receivers", name + ".csv"))
        r = read_csv(os.path.join(args.reference, "receivers", name + ".csv"))
        axr = fig.add_subplot(grid[k, 1])
        misfits = []
        for comp, colour in (("uz", "C0"), ("ux", "C1")):
            axr.plot(r["t"], r[comp], color=colour, lw=1.6, alpha=0.5, label=f"{comp} all-DEM")
            axr.plot(c["t"], c[comp], color=colour, lw=0.8, ls="--", label=f"{comp} coupled")
            n = min(len(r[comp]), len(c[comp]))
            norm = np.sqrt(np.sum(r[comp][:n] ** 2))
            misfits.append(np.sqrt(np.sum((c[comp][:n] - r[comp][:n]) ** 2)) / norm if norm > 0 else float("nan"))
        axr.set_ylabel(name)
        axr.set_title(f"{name}: uz {100 * misfits[0]:.1f} %, ux {100 * misfits[1]:.1f} % (relative L2)", fontsize=8)
        if k == 0:
            axr.legend(fontsize=6, ncol=2)
        print(f"{name}: coupled against all-DEM, uz {100 * misfits[0]:.2f} %, ux {100 * misfits[1]:.2f} %")
    axr.set_xlabel("t (s)")

    energy = read_csv(os.path.join(args.coupled, "energy.csv"))
    axe = fig.add_subplot(grid[:, 2])
    for column in ("dem.kinetic", "dem.strain", "dem.released", "sem.kinetic", "sem.strain", "sem.absorbed",
                   "dem.source_work"):
        if column in energy:
            axe.plot(energy["t"], energy[column], label=column.replace("released", "dissipated (fracture)"))
    work = np.max(np.abs(energy["dem.source_work"]))
    axe.plot(energy["t"], energy["balance"], "k--", label="balance")
    axe.set_title(f"coupled energy (J/m)\nmax |balance| / source work {np.max(np.abs(energy['balance'])) / work:.2e}",
                  fontsize=9)
    axe.set_xlabel("t (s)")
    axe.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(args.output, dpi=120)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
