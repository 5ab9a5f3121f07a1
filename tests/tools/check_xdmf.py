#!/usr/bin/python3
"""Checks an XDMF file written by this project the way a reader would use it (run with Debian's /usr/bin/python3).

    check_xdmf.py FILE.xdmf [--same-as OTHER.xdmf] [--render PNG]

Parses the XML (xml.etree: a conforming XML parser), and for every grid of every temporal collection checks that
each DataItem names an HDF5 dataset that exists with the declared dimensions and number type, that the topology's
connectivity indexes existing geometry points, that node- and cell-centred attributes have one row per point or
element, and that the times increase. --same-as: the other file indexes the same times, and every dataset it names
holds the same values (bit for bit). --render: if ParaView's pvpython is installed, loads the file with ParaView's
XDMF reader, checks that it reads the declared numbers of times, points and cells, and renders the last time to
PNG (skipped, and said so, if ParaView is absent). Prints a summary;
exit status 1 with the first problem found.
"""
import argparse
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET

import h5py
import numpy as np

TYPES = {("Float", "8"): np.float64, ("Float", "4"): np.float32, ("Int", "4"): np.int32, ("Int", "8"): np.int64,
         ("UChar", "1"): np.uint8, ("UInt", "1"): np.uint8}


class Problem(Exception):
    pass


def dataset(item, base, files):
    if item.get("Format") != "HDF":
        raise Problem(f"DataItem format {item.get('Format')!r}, expected HDF")
    text = (item.text or "").strip()
    if ":" not in text:
        raise Problem(f"DataItem {text!r} is not FILE.h5:/path")
    name, path = text.split(":", 1)
    file_path = os.path.join(base, name)
    if file_path not in files:
        if not os.path.exists(file_path):
            raise Problem(f"{text}: file {file_path} does not exist")
        files[file_path] = h5py.File(file_path, "r")
    h5 = files[file_path]
    if path not in h5:
        raise Problem(f"{text}: no such dataset")
    data = h5[path]
    dims = tuple(int(d) for d in item.get("Dimensions").split())
    if data.shape != dims:
        raise Problem(f"{text}: shape {data.shape}, the XDMF declares {dims}")
    key = (item.get("NumberType", "Float"), item.get("Precision", "4"))
    if key not in TYPES or data.dtype != TYPES[key]:
        raise Problem(f"{text}: dtype {data.dtype}, the XDMF declares {key}")
    return text, data


def check(xdmf_path):
    base = os.path.dirname(os.path.abspath(xdmf_path))
    files = {}
    root = ET.parse(xdmf_path).getroot()
    if root.tag != "Xdmf":
        raise Problem(f"root element {root.tag}, expected Xdmf")
    summary, content = [], {}
    last_points, last_cells, n_times = 0, 0, 0
    collections = root.findall("./Domain/Grid")
    if not collections:
        raise Problem("no grid in the domain")
    for collection in collections:
        if collection.get("GridType") != "Collection" or collection.get("CollectionType") != "Temporal":
            raise Problem(f"grid {collection.get('Name')} is not a temporal collection")
        times = []
        for grid in collection.findall("Grid"):
            times.append(float(grid.find("Time").get("Value")))
            topology, geometry = grid.find("Topology"), grid.find("Geometry")
            n_elements = int(topology.get("NumberOfElements"))
            _, points = dataset(geometry.find("DataItem"), base, files)
            if geometry.get("GeometryType") not in ("XY", "XYZ") or points.shape[1] != len(geometry.get("GeometryType")):
                raise Problem(f"{grid.get('Name')}: geometry {geometry.get('GeometryType')} with shape {points.shape}")
            n_points = points.shape[0]
            name, connectivity = dataset(topology.find("DataItem"), base, files)
            if connectivity.shape[0] != n_elements:
                raise Problem(f"{name}: {connectivity.shape[0]} rows for NumberOfElements={n_elements}")
            values = connectivity[()]
            if values.size and (values.min() < 0 or values.max() >= n_points):
                raise Problem(f"{name}: indices in [{values.min()}, {values.max()}], geometry has {n_points} points")
            if topology.get("TopologyType") == "Quadrilateral" and values.size:
                xy = points[()][:, :2]
                corners = xy[values]  # cells × 4 × 2
                area = 0.5 * np.sum(corners[:, :, 0] * np.roll(corners[:, :, 1], -1, axis=1)
                                    - np.roll(corners[:, :, 0], -1, axis=1) * corners[:, :, 1], axis=1)
                if area.min() <= 0.0:
                    raise Problem(f"{name}: {np.count_nonzero(area <= 0)} quadrilaterals are not counter-clockwise")
            for attribute in grid.findall("Attribute"):
                name, data = dataset(attribute.find("DataItem"), base, files)
                rows = n_points if attribute.get("Center") == "Node" else n_elements
                if data.shape[0] != rows:
                    raise Problem(f"{name}: {data.shape[0]} rows, the {attribute.get('Center')}-centred attribute "
                                  f"needs {rows}")
                content[(collection.get("Name"), times[-1], attribute.get("Name"))] = data[()]
            content[(collection.get("Name"), times[-1], "geometry")] = points[()]
        last_points += n_points
        last_cells += n_elements
        n_times = max(n_times, len(times))
        if any(b <= a for a, b in zip(times, times[1:])):
            raise Problem(f"collection {collection.get('Name')}: times do not increase: {times}")
        summary.append(f"{collection.get('Name')}: {len(times)} times from {times[0]:.6g} to {times[-1]:.6g} s")
    for h5 in files.values():
        h5.close()
    return summary, content, (n_times, last_points, last_cells)


def paraview_command():
    """pvpython or pvbatch (Debian: python3-paraview, paraview), under xvfb-run when there is no display."""
    for name in ("pvbatch", "pvbatch3.11", "pvpython"):
        program = shutil.which(name)
        if program:
            if not os.environ.get("DISPLAY") and shutil.which("xvfb-run"):
                return ["xvfb-run", "-a", program]
            return [program]
    return None


def render(xdmf_path, png, expected):
    command = paraview_command()
    if command is None:
        print("render: ParaView (pvbatch/pvpython: Debian packages paraview, python3-paraview) is not installed: "
              "not rendered")
        return
    script = f"""
from paraview.simple import *
reader = XDMFReader(FileNames=[{os.path.abspath(xdmf_path)!r}])
times = list(reader.TimestepValues) or [0.0]
reader.UpdatePipeline(times[-1])
info = reader.GetDataInformation()
print("PARAVIEW", len(times), info.GetNumberOfPoints(), info.GetNumberOfCells())
view = GetActiveViewOrCreate('RenderView')
view.ViewTime = times[-1]
display = Show(reader, view)
arrays = reader.PointData.keys()
if arrays:
    ColorBy(display, ('POINTS', arrays[0], 'Magnitude'))
    display.RescaleTransferFunctionToDataRange(True, False)
ResetCamera(view)
SaveScreenshot({os.path.abspath(png)!r}, view, ImageResolution=[800, 450])
"""
    with open(png + ".py", "w") as file:
        file.write(script)
    # xvfb-run -a sometimes starts the client before its X server accepts connections ("bad X server
    # connection"): try a few times.
    for attempt in range(4):
        result = subprocess.run(command + [png + ".py"], capture_output=True, text=True, timeout=600)
        if result.returncode == 0 or "bad X server connection" not in result.stderr:
            break
    line = next((l for l in result.stdout.splitlines() if l.startswith("PARAVIEW")), None)
    if result.returncode != 0 or line is None or not os.path.exists(png):
        raise Problem(f"ParaView could not load and render the file: {result.stderr[-1500:]}")
    n_times, n_points, n_cells = (int(v) for v in line.split()[1:])
    # ParaView merges the collections of one file into a multiblock: its totals are the sums over collections.
    if (n_times, n_points, n_cells) != expected:
        raise Problem(f"ParaView reads {n_times} times, {n_points} points, {n_cells} cells; the file declares "
                      f"{expected}")
    print(f"render: ParaView ({os.path.basename(command[-1])}) read {n_times} times, {n_points} points, {n_cells} "
          f"cells, as declared; rendered the last time to {png}")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("xdmf")
    parser.add_argument("--same-as")
    parser.add_argument("--render")
    args = parser.parse_args()
    try:
        summary, content, expected = check(args.xdmf)
        print(f"{args.xdmf}: " + "; ".join(summary) + f"; {len(content)} datasets checked")
        if args.same_as:
            _, other, _ = check(args.same_as)
            if sorted(other) != sorted(content):
                raise Problem(f"{args.same_as} indexes other grids or times than {args.xdmf}")
            differing = [key for key in content if not np.array_equal(content[key], other[key])]
            if differing:
                raise Problem(f"{len(differing)} datasets differ from {args.same_as}, e.g. {differing[0]}")
            print(f"same as {args.same_as}: {len(content)} datasets identical")
        if args.render:
            render(args.xdmf, args.render, expected)
    except (Problem, OSError, ET.ParseError, KeyError, ValueError) as error:
        print(f"check_xdmf: {args.xdmf}: {error}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
