#!/usr/bin/env python3
"""Writes the coupled configurations of the patch-geometry cases (issue 11) and their monolithic references.

    python3 scripts/make_patch_configs.py [--size ci|reference] [--spacing A] [--output DIR]

Each case is a coupled DEM-SEM run of Lamb's half-space (rho = 2200 kg/m^3, E = 18.8 GPa, nu = 0.25; the SEM of
configs/lamb_sem_small.toml, or of configs/lamb_sem.toml at the reference size) with a DEM patch placed as the
case says, and a standalone SEM run of the same mesh without the hole (the monolithic reference), with the same
source and every receiver of both participants. Every case uses the Lamb configurations' coupling defaults
(a 60 m band, the linear ramp of alpha, the models tied at every particle where both are present); only the
geometry changes. The files are committed (configs/patches/); this script documents how they were made.

Cases (names of the files):
  buried          a rectangle with all four sides inside the SEM
  buried_voronoi  the same with the Voronoi packing
  tilted          a buried parallelogram band dipping 30 degrees
  source          a surface patch holding the source (the DEM's [source], a vertical point force)
  explosive       a buried patch holding an explosive (isotropic moment) source in its DEM-only region, on a
                  lattice particle (the monolithic SEM has the same source)
  fault           a band dipping 60 degrees that reaches the free surface with one side only
"""
import argparse
import math
import os

CASES = ["buried", "buried_voronoi", "tilted", "source", "explosive", "fault"]


def lattice_particle_near(origin, spacing, x, z):
    """The triangular-lattice site nearest (x, z) of the lattice through `origin` (rows below it, odd rows shifted
    by half a spacing: dem_solver/src/packing.cpp)."""
    row_height = 0.5 * math.sqrt(3.0) * spacing
    r = round((origin[1] - z) / row_height)
    shift = 0.5 if r % 2 == 1 else 0.0
    c = round((x - origin[0]) / spacing - shift)
    return origin[0] + (c + shift) * spacing, origin[1] - r * row_height


def parallelogram(cx, cz, dip_deg, thickness, length):
    """Counter-clockwise vertices of a band of `thickness` (across) and `length` (along dip), centred at (cx, cz),
    dipping `dip_deg` to the right."""
    d = math.radians(dip_deg)
    ux, uz = math.cos(d), -math.sin(d)  # down dip
    nx, nz = math.sin(d), math.cos(d)   # across, upwards
    h, l = thickness / 2.0, length / 2.0
    points = [(cx - l * ux - h * nx, cz - l * uz - h * nz), (cx + l * ux - h * nx, cz + l * uz - h * nz),
              (cx + l * ux + h * nx, cz + l * uz + h * nz), (cx - l * ux + h * nx, cz - l * uz + h * nz)]
    area = sum(points[i][0] * points[(i + 1) % 4][1] - points[(i + 1) % 4][0] * points[i][1] for i in range(4))
    return points if area > 0 else points[::-1]


def geometry(case, size, spacing):
    """(overlap lines, free sides, lattice origin, sem receivers, dem receivers, dem source or None)."""
    s = 1.0 if size == "ci" else 1.5  # the reference size scales the patches up
    if case in ("buried", "buried_voronoi"):
        x0, x1, z0, z1 = 300.0, 300.0 + 300.0 * s, -120.0 - 240.0 * s, -120.0
        overlap = ["xmin = %g" % x0, "xmax = %g" % x1, "zmin = %g" % z0, "zmax = %g" % z1]
        centre = (0.5 * (x0 + x1), 0.5 * (z0 + z1))
        return (overlap, [], (x0, z1),
                [("x250", 250, 0), ("x450", 450, 0), ("x1000", 1000, 0), ("b1000_250", 1000, -250),
                 ("b200_400", 200, -400)],
                [("centre", centre[0], centre[1])], None)
    if case == "explosive":
        x0, x1, z0, z1 = 300.0, 300.0 + 300.0 * s, -100.0 - 300.0 * s, -100.0
        overlap = ["xmin = %g" % x0, "xmax = %g" % x1, "zmin = %g" % z0, "zmax = %g" % z1]
        source = lattice_particle_near((x0, z1), spacing, 0.5 * (x0 + x1), 0.5 * (z0 + z1))
        # No receiver on the vertical through the source, where ux vanishes (a relative misfit of nothing).
        return (overlap, [], (x0, z1),
                [("x250", 250, 0), ("x600", 600, 0), ("x1000", 1000, 0), ("b1000_250", 1000, -250),
                 ("b200_400", 200, -400)],
                [("inside", 0.5 * (x0 + x1) - 50.0 * s, 0.5 * (z0 + z1) + 50.0 * s)], source)
    if case == "tilted":
        vertices = parallelogram(450.0, -280.0, 30.0, 180.0 * s, 360.0 * s)
        return (vertices, [], vertices[3],
                [("x250", 250, 0), ("x450", 450, 0), ("x1000", 1000, 0), ("b1000_250", 1000, -250),
                 ("b200_400", 200, -400)],
                [("centre", 450.0, -280.0)], None)
    if case == "source":
        x0, x1, z0 = -150.0 * s, 250.0 * s, -200.0 * s
        overlap = ["xmin = %g" % x0, "xmax = %g" % x1, "zmin = %g" % z0, "zmax = 0", 'free_surface = ["top"]']
        return (overlap, None, (x0, 0.0),
                [("x500", 500, 0), ("x1000", 1000, 0), ("b500_250", 500, -250), ("bm300_300", -300 * s, -300 * s)],
                [("x100", 100, 0), ("b50_100", 50, -100)], (0.0, 0.0))
    if case == "fault":
        depth, thickness = 300.0 * s, 200.0 * s
        dip = math.radians(60.0)
        top_width = thickness / math.sin(dip)
        shift = depth / math.tan(dip)
        vertices = [(400.0 + shift, -depth), (400.0 + shift + top_width, -depth), (400.0 + top_width, 0.0),
                    (400.0, 0.0)]
        centre = (400.0 + 0.5 * top_width + 0.5 * shift, -0.5 * depth)
        return (vertices, [2], (400.0, 0.0),
                [("x250", 250, 0), ("x1000", 1000, 0), ("b1000_250", 1000, -250), ("b500_400", 500, -400 * s)],
                [("inside", centre[0], centre[1])], None)
    raise ValueError(case)


DESCRIPTION = {
    "buried": "a buried rectangular DEM patch (triangular lattice): all four sides inside the SEM",
    "buried_voronoi": "a buried rectangular DEM patch, Voronoi packing: all four sides inside the SEM",
    "tilted": "a buried DEM band dipping 30 degrees (a convex polygon, lattice)",
    "source": "a surface DEM patch holding the source (the DEM's point force; lattice)",
    "explosive": "a buried DEM patch holding an explosive source in its DEM-only region (lattice)",
    "fault": "a DEM band dipping 60 degrees that reaches the free surface with one side (lattice)",
}


def receivers(prefix, items):
    return "".join('[[%sreceivers]]\nname = "%s"\nx = %.10g\nz = %.10g\n\n' % (prefix, n, x, z) for n, x, z in items)


def write(case, size, spacing, directory):
    overlap, free, origin, sem_receivers, dem_receivers, dem_source = geometry(case, size, spacing)
    box = ("xmin = -800.0\nxmax = 1600.0\nzmin = -1000.0\nzmax = 0.0" if size == "ci" else
           "xmin = -2000.0\nxmax = 2000.0\nzmin = -2000.0\nzmax = 0.0")
    duration = 0.85 if size == "ci" else 1.5
    name = case if size == "ci" else case + "_reference"
    if isinstance(overlap[0], tuple):  # a polygon
        lines = ['type = "polygon"']
        if free:
            lines.append("free_surface = [%s]      # side k runs from vertex k to k + 1" % ", ".join(map(str, free)))
        vertices = "".join("[[coupling.overlap.vertices]]\nx = %.10g\nz = %.10g\n" % v for v in overlap)
    else:
        lines = overlap
        vertices = ""
    if case == "explosive":  # M(t) = R(t) I; 1e6 N·m/m radiates displacements like the Lamb force's
        source = ('type = "ricker"\nmechanism = "explosive"\nx = %.17g\nz = %.17g   # a lattice particle\n'
                  'moment = 1.0e6\ncentral_frequency = 14.5\ndelay = 0.1\n')
    else:
        source = ('type = "ricker"\nx = %g\nz = %g\ndirection = [0.0, -1.0]\namplitude = 2.0e5\n'
                  'central_frequency = 14.5\ndelay = 0.1\n')
    if case == "buried_voronoi":
        packing = ('type = "voronoi"\nspacing = %g\nseeding = "perturbed_lattice"\nperturbation = 0.10\nseed = 2026\n\n'
                   '[dem.packing.calibration]\nmode = "auto"\ntolerance = 0.03\nsample_size = 100.0\n' % spacing)
    else:
        packing = ('type = "triangular_lattice"\nspacing = %g\norigin = [%.10g, %.10g]   # a particle at a corner of the '
                   'patch\n' % (spacing, origin[0], origin[1]))
    text = f"""# Issue 11, case "{case}" ({size} size): {DESCRIPTION[case]}.
# Lamb's half-space and source; the Lamb configurations' coupling defaults (60 m band, linear ramp, the models tied
# wherever both are present). Written by scripts/make_patch_configs.py; the monolithic reference is {name}_sem.toml.
#
#   build/bin/coupler run configs/patches/{name}.toml --output results/patches/{name}

[coupling]
duration = {duration}
dt = "auto"
safety_factor = 0.44
energy_every = 10
url = "tcp://127.0.0.1:*"   # loopback tcp: large interface messages (docs/COUPLING.md)
setup_timeout = 120.0
step_timeout = 30.0
heartbeat_timeout = 4.0     # the set-up messages of a fine band are large (docs/PROTOCOL.md)

[coupling.overlap]
{chr(10).join(lines)}
width = 60.0
profile = "linear_ramp"
minimum = 0.05
multipliers = "band"
{vertices}
[coupling.participants]
point_owner = "dem"
sem = "{{bin}}/sem_solver {{config}} --participant {{name}} --connect {{url}} --output {{output}}/{{name}} --quiet"
dem = "{{bin}}/dem_solver {{config}} --participant {{name}} --connect {{url}} --output {{output}}/{{name}} --quiet"

[sem.material]
density = 2200.0
young_modulus = 18.8e9
poisson_ratio = 0.25

[sem.mesh]
{box}
element_size = 20.0
degree = 4
absorbing = ["left", "right", "bottom"]

"""
    if dem_source is None:
        text += "[sem.source]\n" + source % (0.0, 0.0) + "\n"
    text += receivers("sem.", sem_receivers)
    text += "[dem.material]\ndensity = 2200.0\nyoung_modulus = 18.8e9\npoisson_ratio = 0.25\n\n[dem.packing]\n" + packing + "\n"
    if dem_source is not None:
        text += "[dem.source]              # in the patch's DEM-only region\n" + source % dem_source + "\n"
    text += receivers("dem.", dem_receivers)
    with open(os.path.join(directory, name + ".toml"), "w") as out:
        out.write(text.rstrip() + "\n")
    mono = f"""# The monolithic reference of configs/patches/{name}.toml: the same SEM mesh without the hole, the same source,
# every receiver of both participants. Written by scripts/make_patch_configs.py.
#
#   build/bin/sem_solver configs/patches/{name}_sem.toml --output results/patches/{name}_sem

[material]
density = 2200.0
young_modulus = 18.8e9
poisson_ratio = 0.25

[mesh]
{box}
element_size = 20.0
degree = 4
absorbing = ["left", "right", "bottom"]

[source]
{source % (dem_source if dem_source else (0.0, 0.0))}
[time]
duration = {duration}
dt = "auto"
courant_number = 0.3

{receivers("", sem_receivers + dem_receivers)}[output]
seismogram_every = 1
energy_every = 10
progress_interval = 5.0
"""
    with open(os.path.join(directory, name + "_sem.toml"), "w") as out:
        out.write(mono)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--size", choices=["ci", "reference"], default="ci")
    parser.add_argument("--spacing", type=float, default=2.5, help="DEM spacing, m (default 2.5)")
    parser.add_argument("--output", default=os.path.join(os.path.dirname(__file__), "..", "configs", "patches"))
    parser.add_argument("cases", nargs="*", default=CASES)
    args = parser.parse_args()
    os.makedirs(args.output, exist_ok=True)
    for case in args.cases:
        write(case, args.size, args.spacing, args.output)


if __name__ == "__main__":
    main()
