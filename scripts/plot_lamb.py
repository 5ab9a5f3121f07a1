#!/usr/bin/python3
"""Plots seismograms of one or more runs against the analytic Lamb solution and prints the misfits.

    /usr/bin/python3 scripts/plot_lamb.py --run SEM=results/lamb_sem/sem \
        --analytic results/lamb_sem/analytic --output results/lamb_sem/lamb_sem.png [--receivers x500 x1000]

Each run directory holds seismograms.h5 (written by sem_solver, dem_solver, coupler or lamb_analytic).
The misfit of a component c at a receiver is the relative L2 norm ||c_run - c_exact|| / ||c_exact|| over the
run's whole time window, the exact solution being interpolated linearly onto the run's samples.
Needs Debian's python3-h5py, python3-numpy and python3-matplotlib (hence /usr/bin/python3).
"""
import argparse
import sys

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def read_run(directory):
    path = f"{directory}/seismograms.h5"
    try:
        with h5py.File(path, "r") as f:
            return {name: {"x": float(g.attrs["x"]), "t": g["t"][()], "ux": g["ux"][()], "uz": g["uz"][()]}
                    for name, g in f.items()}
    except OSError as error:
        sys.exit(f"plot_lamb.py: cannot read {path}: {error}")


def relative_l2(t, values, t_ref, reference):
    exact = np.interp(t, t_ref, reference)
    norm = np.linalg.norm(exact)
    return np.linalg.norm(values - exact) / norm if norm > 0 else float("nan")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--run", action="append", required=True, metavar="LABEL=DIR",
                        help="a run to plot (repeatable)")
    parser.add_argument("--analytic", required=True, metavar="DIR", help="lamb_analytic output directory")
    parser.add_argument("--receivers", nargs="*", help="receivers to plot (default: all of the analytic run)")
    parser.add_argument("--output", required=True, help="PNG file to write")
    args = parser.parse_args()

    exact = read_run(args.analytic)
    runs = []
    for item in args.run:
        label, _, directory = item.partition("=")
        if not directory:
            sys.exit(f"plot_lamb.py: --run expects LABEL=DIR, got {item!r}")
        runs.append((label, read_run(directory)))
    receivers = args.receivers or sorted(exact, key=lambda n: exact[n]["x"])

    fig, axes = plt.subplots(len(receivers), 2, figsize=(12, 2.6 * len(receivers)), sharex=True, squeeze=False)
    print(f"{'run':>10} {'receiver':>9} {'misfit uz':>10} {'misfit ux':>10}")
    for row, name in enumerate(receivers):
        if name not in exact:
            sys.exit(f"plot_lamb.py: receiver {name!r} is not in the analytic run")
        ref = exact[name]
        for column, component in enumerate(("uz", "ux")):
            ax = axes[row][column]
            ax.plot(ref["t"], ref[component], "k-", lw=2.0, label="analytic (Lamb)")
            for label, run in runs:
                if name in run:
                    ax.plot(run[name]["t"], run[name][component], "--", lw=1.2, label=label)
            ax.set_ylabel(f"{component} (m)")
            ax.set_title(f"{name} (x = {ref['x']:.0f} m): {component}", fontsize=9)
            ax.grid(alpha=0.3)
        for label, run in runs:
            if name in run:
                r = run[name]
                mz = relative_l2(r["t"], r["uz"], ref["t"], ref["uz"])
                mx = relative_l2(r["t"], r["ux"], ref["t"], ref["ux"])
                print(f"{label:>10} {name:>9} {100 * mz:9.3f}% {100 * mx:9.3f}%")
    axes[0][0].legend(fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle("Lamb's problem: vertical Ricker line force (fc = 14.5 Hz) on a half-space; z up")
    fig.tight_layout()
    fig.savefig(args.output, dpi=120)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
