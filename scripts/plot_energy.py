#!/usr/bin/python3
"""Fig. 4b of the paper: the energy in each model of a coupled run and the total, against time.

    /usr/bin/python3 scripts/plot_energy.py results/lamb_coupled_small/energy.csv --output energy.png

Reads the coupler's energy.csv (columns t, <participant>.<energy>, total_mechanical, balance, drift) and draws
each participant's kinetic + strain energy, their sum, the work of the source, the energy absorbed by the
Stacey edges, and the balance (which should stay near zero). Prints the largest |balance| / source work and the
largest interface drift.
"""
import argparse
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("energy_csv")
    parser.add_argument("--output", required=True)
    args = parser.parse_args()
    try:
        data = np.genfromtxt(args.energy_csv, delimiter=",", names=True, deletechars="")
    except OSError as error:
        sys.exit(f"plot_energy.py: cannot read {args.energy_csv}: {error}")
    names = data.dtype.names
    participants = sorted({n.split(".")[0] for n in names if "." in n})
    t = data["t"]
    fig, ax = plt.subplots(figsize=(9, 4.5))
    source = np.zeros_like(t)
    absorbed = np.zeros_like(t)
    for p in participants:
        mechanical = data[f"{p}.kinetic"] + sum(data[f"{p}.{k}"] for k in ("strain", "contact") if f"{p}.{k}" in names)
        ax.plot(t, mechanical, label=f"{p}: kinetic + strain" + (" + contact" if f"{p}.contact" in names else ""))
        for term, label in (("released", "dissipated by failing links"), ("friction", "dissipated by friction")):
            if f"{p}.{term}" in names and np.abs(data[f"{p}.{term}"]).max() > 0.0:
                ax.plot(t, data[f"{p}.{term}"], "-.", label=f"{p}: {label}")
        if f"{p}.source_work" in names:
            source += data[f"{p}.source_work"]
        if f"{p}.absorbed" in names:
            absorbed += data[f"{p}.absorbed"]
    ax.plot(t, data["total_mechanical"], "k-", lw=2, label="total (both models)")
    ax.plot(t, source, "k:", label="work of the source")
    ax.plot(t, absorbed, "--", label="absorbed by the Stacey edges")
    ax.plot(t, data["balance"], "r-", lw=0.8, label="balance (should stay ~0)")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("energy (J/m)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Energy transfer through the coupling zone")
    fig.tight_layout()
    fig.savefig(args.output, dpi=120)
    scale = max(np.abs(source).max(), 1e-300)
    print(f"max |balance| / source work = {np.abs(data['balance']).max() / scale:.3e}; "
          f"max interface drift = {data['drift'].max():.3e} m")
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
