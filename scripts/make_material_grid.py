#!/usr/bin/python3
"""Writes a material grid for the SEM's [material.grid] (docs/SEM.md, "Gridded media").

The file layout (HDF5, SI units; what sem_solver reads, common/include/cosim/common/material_grid.hpp):

    /x             (nx)      m, increasing
    /z             (nz)      m, increasing (z up: from the deepest row to the shallowest)
    /density       (nz, nx)  kg/m^3, density[iz, ix] at (x[ix], z[iz])
    /p_wave_speed  (nz, nx)  m/s
    /s_wave_speed  (nz, nx)  m/s

Values are interpolated bilinearly between the nodes. A coordinate written twice in a row (z[k] == z[k+1], not at
either end) is a sharp interface: row k holds the values just below it, row k+1 those just above, and the SEM gives
each element its own side where the interface lies on element edges.

From the command line, a model of horizontal layers, listed from the top down, each with its values at its top and
(optionally) at its bottom, linear in z in between; layer boundaries are written as interfaces:

    /usr/bin/python3 scripts/make_material_grid.py OUT.h5 --x -800 1600 --dx 100 --dz 20 \\
        --layer 0 -300   1900 2000 1154.7005383792516   2100 2600 1501.110699893027 \\
        --layer -300 -1000   2200 3202.2719207689803 1848.8325554743508

(ZTOP ZBOTTOM RHO VP VS [RHO VP VS]: m, kg/m^3, m/s). From Python, any 2-D model:

    import sys; sys.path.insert(0, "scripts")
    import make_material_grid
    make_material_grid.write_material_grid("model.h5", x, z, density, vp, vs)   # numpy arrays, (nz, nx) fields

write_material_grid() checks what sem_solver checks (shapes, increasing axes, finite and physical values: density > 0,
vs > 0, vp > 2 vs / sqrt(3)), so that a bad model fails here, naming the node. Needs Debian's python3-h5py and
python3-numpy (hence /usr/bin/python3).
"""

import argparse
import math
import sys

import h5py
import numpy as np


def check_axis(name, axis):
    """Increasing, a coordinate repeated at most once in a row and never at either end (an interface)."""
    if axis.ndim != 1 or axis.size < 2:
        raise ValueError(f"/{name} must be a 1-D array of at least 2 coordinates, got shape {axis.shape}")
    if not np.all(np.isfinite(axis)):
        raise ValueError(f"/{name} has non-finite coordinates")
    steps = np.diff(axis)
    if np.any(steps < 0):
        k = int(np.argmax(steps < 0))
        raise ValueError(f"/{name} is not increasing: {name}[{k}] = {axis[k]}, {name}[{k + 1}] = {axis[k + 1]}")
    repeats = np.flatnonzero(steps == 0)
    for k in repeats:
        if k == 0 or k + 2 == axis.size:
            raise ValueError(f"/{name} repeats its {'first' if k == 0 else 'last'} coordinate {axis[k]}")
        if k + 1 in repeats:
            raise ValueError(f"/{name} has the coordinate {axis[k]} three times (from index {k})")


def write_material_grid(path, x, z, density, p_wave_speed, s_wave_speed, description=""):
    """Writes the layout above; fields of shape (len(z), len(x)). Raises ValueError naming a bad node."""
    x = np.asarray(x, dtype=np.float64)
    z = np.asarray(z, dtype=np.float64)
    check_axis("x", x)
    check_axis("z", z)
    fields = {}
    for name, values in (("density", density), ("p_wave_speed", p_wave_speed), ("s_wave_speed", s_wave_speed)):
        values = np.asarray(values, dtype=np.float64)
        if values.shape != (z.size, x.size):
            raise ValueError(f"/{name} has shape {values.shape}; expected (nz, nx) = ({z.size}, {x.size})")
        fields[name] = values
    rho, vp, vs = fields["density"], fields["p_wave_speed"], fields["s_wave_speed"]
    for name, bad in (("density", ~np.isfinite(rho) | ~(rho > 0)), ("s_wave_speed", ~np.isfinite(vs) | ~(vs > 0)),
                      ("p_wave_speed", ~np.isfinite(vp) | ~(vp > 2.0 * vs / math.sqrt(3.0)))):
        if np.any(bad):
            iz, ix = (int(i) for i in np.argwhere(bad)[0])
            raise ValueError(f"/{name}[{iz}][{ix}] at (x, z) = ({x[ix]}, {z[iz]}) m: density {rho[iz, ix]}, "
                             f"vp {vp[iz, ix]}, vs {vs[iz, ix]}: need density > 0, vs > 0, vp > 2 vs / sqrt(3)")
    with h5py.File(path, "w") as f:
        f.create_dataset("x", data=x).attrs["units"] = "m"
        f.create_dataset("z", data=z).attrs["units"] = "m"
        for name, units in (("density", "kg/m^3"), ("p_wave_speed", "m/s"), ("s_wave_speed", "m/s")):
            f.create_dataset(name, data=fields[name]).attrs["units"] = units
        f.attrs["layout"] = "x (nx), z (nz), fields (nz, nx); bilinear; a repeated coordinate is an interface"
        f.attrs["created_by"] = "scripts/make_material_grid.py"
        if description:
            f.attrs["description"] = description


def nodes(start, stop, spacing):
    """start, ..., stop (increasing), about `spacing` apart, both ends included."""
    n = max(1, int(math.ceil(abs(stop - start) / spacing - 1e-9)))
    return np.linspace(start, stop, n + 1)


def layered_grid(x_range, dx, dz, layers):
    """x, z and the fields of horizontal layers [(z_top, z_bottom, top_values, bottom_values)], top down, each
    values (density, vp, vs) linear in z within the layer; boundaries between layers repeated (interfaces)."""
    x = nodes(x_range[0], x_range[1], dx)
    rows = []  # (z, values), deepest first once reversed
    for k, (z_top, z_bottom, top, bottom) in enumerate(layers):
        if not z_bottom < z_top:
            raise ValueError(f"layer {k}: expected ZBOTTOM < ZTOP, got {z_top} {z_bottom}")
        if k > 0 and z_top != layers[k - 1][1]:
            raise ValueError(f"layer {k} starts at z = {z_top} m, but layer {k - 1} ends at {layers[k - 1][1]} m: "
                             "layers must be contiguous")
        for zz in nodes(z_bottom, z_top, dz)[::-1]:  # from its top down
            t = (z_top - zz) / (z_top - z_bottom)
            rows.append((zz, tuple(a + t * (b - a) for a, b in zip(top, bottom))))
    rows.reverse()  # z increasing; each interior boundary appears twice: the lower layer's row first
    z = np.array([r[0] for r in rows])
    values = np.array([r[1] for r in rows])  # (nz, 3)
    fields = [np.repeat(values[:, c:c + 1], x.size, axis=1) for c in range(3)]
    return x, z, fields


def main(argv):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("output", help="the HDF5 file to write")
    parser.add_argument("--x", nargs=2, type=float, required=True, metavar=("XMIN", "XMAX"), help="m")
    parser.add_argument("--dx", type=float, default=100.0, help="node spacing in x, m (default 100)")
    parser.add_argument("--dz", type=float, default=10.0, help="largest node spacing in z inside a layer, m")
    parser.add_argument("--layer", nargs="+", type=float, action="append", required=True,
                        metavar="VALUE", help="ZTOP ZBOTTOM RHO VP VS [RHO VP VS]: a layer, top down")
    args = parser.parse_args(argv)
    layers = []
    for spec in args.layer:
        if len(spec) not in (5, 8):
            parser.error(f"--layer takes ZTOP ZBOTTOM RHO VP VS [RHO VP VS], got {len(spec)} numbers")
        top = tuple(spec[2:5])
        layers.append((spec[0], spec[1], top, tuple(spec[5:8]) if len(spec) == 8 else top))
    if not args.x[1] > args.x[0] or not args.dx > 0 or not args.dz > 0:
        parser.error("need XMAX > XMIN, --dx > 0 and --dz > 0")
    x, z, (rho, vp, vs) = layered_grid(args.x, args.dx, args.dz, layers)
    description = "layers (z top, z bottom, values at top, values at bottom): " + "; ".join(
        f"{a:g} {b:g} {t} {u}" for a, b, t, u in layers)
    try:
        write_material_grid(args.output, x, z, rho, vp, vs, description)
    except ValueError as error:
        sys.exit(f"make_material_grid.py: {error}")
    print(f"wrote {args.output}: {x.size} x {z.size} nodes, x in [{x[0]:g}, {x[-1]:g}] m, z in [{z[0]:g}, {z[-1]:g}] m, "
          f"{int(np.sum(np.diff(z) == 0))} interfaces")


if __name__ == "__main__":
    main(sys.argv[1:])
