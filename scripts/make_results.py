#!/usr/bin/python3
"""Writes docs/RESULTS.md, the table of verified numbers, from the records the tests write.

    ctest --test-dir build -j2                       # the tests write build/results/*.jsonl
    /usr/bin/python3 scripts/make_results.py         # writes docs/RESULTS.md
    /usr/bin/python3 scripts/make_results.py --check # CI: fails, with a diff, if docs/RESULTS.md differs

Each record is one JSON line written by tests/support/results_record.hpp: a key ("coupled_lamb.small.x1000.
vs_monolithic.uz", whose first part names the table's section), the value, the relation and target the test
asserts, whether the value meets it, the unit, a description and the test case's name. Values are printed to 3
significant digits, so that round-off differences between CPUs do not change the table; quantities at round-off
(recorded as such) show only that they meet their bound.

--check also fails when there are no records, when a key of the committed table has no record (a test that
stopped recording, or did not run) and when a key is recorded twice.

The records of test cases tagged [slow] (build/results/reference/) are not part of the CI-sized table:
--refresh-reference merges them into docs/results/reference.jsonl, a committed file whose rows the table's
reference section shows as recorded. Standard library only (Debian's /usr/bin/python3).
"""

import argparse
import difflib
import json
import math
import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent

# The table's sections, in order: (the keys' first part, title, the test sources that record them).
SECTIONS = [
    ("coupled_lamb", "Coupled Lamb's problem (a DEM patch in the SEM)", "tests/coupler/test_lamb_coupled.cpp"),
    ("swapping", "Swapping a solver (SEM + SEM, SEM + Voronoi DEM)", "tests/coupler/test_lamb_swapping.cpp"),
    ("patches", "DEM patches of any shape", "tests/coupler/test_patch_cases.cpp"),
    ("coupled_layered", "A layer over a half-space, coupled (against the layered monolithic SEM)",
     "tests/coupler/test_layered_coupled.cpp"),
    ("fracture_coupled", "Fracture in the coupled run (against the DEM over the whole domain)",
     "tests/coupler/test_fracture_coupled.cpp"),
    ("plane_waves", "Plane waves crossing the overlap",
     "tests/coupler/test_plane_wave_crossing.cpp, test_plane_wave_oblique.cpp"),
    ("coupling_loop", "The coupling loop (SEM + point masses, in one process)", "tests/coupler/test_coupling_loop.cpp"),
    ("coupling_run", "Coupled runs: processes, restarts, a participant in Python", "tests/coupler/test_coupler_run.cpp"),
    ("sem", "SEM alone", "tests/sem_solver/"),
    ("dem", "DEM alone", "tests/dem_solver/"),
    ("analytic", "The analytic solutions", "tests/common/test_lamb_analytic.cpp, test_layered_analytic.cpp"),
    ("mpi", "MPI runs against the serial run", "tests/sem_solver/test_sem_mpi.cpp"),
]

# The documented scripts that give the reference-size numbers and the benchmarks (what each prints is not
# regenerated here: quote it with the command and the machine it ran on).
REFERENCE_SCRIPTS = [
    ("SIZE=reference bash scripts/run_patch_cases.sh",
     "the patch cases in the 4 km x 2 km box of configs/lamb_sem.toml: misfits, drifts, energy balances "
     "(results/patches/reference_2.5/table.md)"),
    ("bash scripts/run_lamb_coupled.sh",
     "the coupled Lamb reference problem of the paper, its monolithic SEM and Lamb's solution: misfits and the "
     "two figures"),
    ("bash scripts/run_lamb_sem.sh", "Lamb's problem in the SEM alone at the reference size: misfits and a figure"),
    ("bash scripts/run_fracture_coupled.sh",
     "fracture in the coupled run and its all-DEM reference: the damage map, the seismograms, the energy budget "
     "(results/fracture_coupled/fracture.png)"),
    ("bash scripts/lamb_dt_study.sh", "the SEM's Lamb misfit against the time step (Courant number)"),
    ("bash scripts/bench_kernels.sh",
     "kernel and memory benchmarks (SEM step and K u, DEM links, 1 and 2 threads): medians and each target's "
     "ratio"),
    ("bash scripts/bench_mpi.sh",
     "the SEM on 1 MPI rank against 2 on the reference mesh: medians of the time loop and the speed-up"),
    ("bash scripts/bench_coupled.sh",
     "wall time of `coupler run` with processes against --single-process, the coupler's time per level, the "
     "round trip of one exchange"),
    ("bash scripts/bench_dem_mpi.sh",
     "the DEM at 1 M particles (configs/bench_dem_1m.toml) on 1 and 2 MPI ranks: medians of the time loop and of "
     "the whole run, the speed-up"),
]

SECTION_TITLES = {key: title for key, title, _ in SECTIONS}
RELATION_SIGNS = {"<": "<", "<=": "≤", ">": ">", ">=": "≥", "==": "="}
UNIT_SUFFIXES = {"m": " m", "m/s": " m/s", "J/m": " J/m", "deg": " deg", "ratio": "", "count": "", "fraction": " %"}


class RecordError(Exception):
    pass


def read_records(paths):
    """Every record of the given .jsonl files, in a stable order (by key); refuses a key recorded twice."""
    records = {}
    for path in sorted(paths):
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if not line.strip():
                continue
            try:
                record = json.loads(line)
            except json.JSONDecodeError as error:
                raise RecordError(f"{path}:{number}: not a JSON record: {error}") from None
            missing = {"key", "value", "relation", "target", "met", "unit", "shown", "description", "test"} - set(record)
            if missing:
                raise RecordError(f"{path}:{number}: record without {', '.join(sorted(missing))}")
            key = record["key"]
            if key in records:
                raise RecordError(f"{path}:{number}: key '{key}' recorded twice (also by test "
                                  f"'{records[key]['test']}')")
            records[key] = record
    return records


def natural_key(text):
    """Sorts "x250" before "x1000": digit runs compare as numbers."""
    return [(0, int(part), "") if part.isdigit() else (1, 0, part) for part in re.split(r"(\d+)", text)]


def significant(value, digits=3):
    """`value` to `digits` significant digits, trailing zeros kept ("0.260", "1.40e-4")."""
    if math.isnan(value):
        return "NaN"
    if math.isinf(value):
        return "∞" if value > 0 else "−∞"
    if value == 0:
        return "0"
    magnitude = math.floor(math.log10(abs(float(f"{value:.{digits - 1}e}"))))
    if -3 <= magnitude < 5:
        decimals = max(digits - 1 - magnitude, 0)
        return f"{value:.{decimals}f}"
    mantissa, exponent = f"{value:.{digits - 1}e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def short(value):
    """A target as written in a test: at most 3 significant digits, no trailing zeros."""
    if value == 0:
        return "0"
    text = significant(value)
    if "e" in text:
        mantissa, exponent = text.split("e")
        mantissa = mantissa.rstrip("0").rstrip(".") if "." in mantissa else mantissa
        return f"{mantissa}e{exponent}"
    return text.rstrip("0").rstrip(".") if "." in text else text


def scaled(record, value):
    return 100.0 * value if record["unit"] == "fraction" else value


def format_value(record):
    if record["shown"] == "round_off":
        return "round-off"
    if record["shown"] == "wall_time":
        return "wall time"
    if record["unit"] == "count":
        return str(int(record["value"]))
    return significant(scaled(record, record["value"])) + UNIT_SUFFIXES[record["unit"]]


def format_target(record):
    suffix = UNIT_SUFFIXES[record["unit"]]
    target = scaled(record, record["target"])
    if record["relation"] == "+-":
        return f"{short(target)} ± {short(scaled(record, record['margin']))}{suffix}"
    if record["unit"] == "count":
        return f"{RELATION_SIGNS[record['relation']]} {int(record['target'])}"
    return f"{RELATION_SIGNS[record['relation']]} {short(target)}{suffix}"


def ctest_command(test_name):
    """The CTest command that runs exactly this test case: its name as an anchored regex, with a '.' for a quote
    (the command is quoted with ')."""
    pattern = "".join("." if c == "'" else ("\\" + c if c in "^$.[]()*+?|\\{}" else c) for c in test_name)
    return f"ctest --test-dir build -R '^{pattern}$'"


def cell(text):
    return text.replace("|", "\\|")


def table(records):
    lines = ["| Quantity | Value | Target | Met | Command |", "|---|---|---|---|---|"]
    for record in sorted(records, key=lambda r: natural_key(r["key"])):
        lines.append("| {} <br>`{}` | {} | {} | {} | `{}` |".format(
            cell(record["description"]), record["key"], format_value(record), cell(format_target(record)),
            "yes" if record["met"] else "**NO**", cell(ctest_command(record["test"]))))
    return lines


def slow_test_cases():
    """(executable, name) of every TEST_CASE tagged [slow] in tests/<folder>/test_*.cpp, sorted."""
    found = []
    pattern = re.compile(r'TEST_CASE\(\s*"((?:[^"\\]|\\.)*)"\s*,\s*"([^"]*)"', re.S)
    for source in sorted((ROOT / "tests").glob("*/test_*.cpp")):
        for match in pattern.finditer(source.read_text(encoding="utf-8")):
            if "[slow]" in match.group(2):
                name = match.group(1).replace('\\"', '"').replace("\\\\", "\\")
                found.append((f"test_{source.parent.name}", name))
    return sorted(found)


def render(records, reference_records):
    sections = {}
    for record in records.values():
        sections.setdefault(record["key"].split(".", 1)[0], []).append(record)
    unknown = sorted(set(sections) - set(SECTION_TITLES))
    n_met = sum(1 for r in records.values() if r["met"])
    out = [
        "# Results",
        "",
        "<!-- Generated by scripts/make_results.py from the records the tests write; do not edit by hand. -->",
        "",
        "Generated: do not edit by hand. Every number below is what a CI-sized test measured and asserted, with "
        "the command that reproduces it. To regenerate after changing a test or the code:",
        "",
        "    ctest --test-dir build -j2                     # the tests record into build/results/",
        "    /usr/bin/python3 scripts/make_results.py       # writes this file",
        "",
        "CI (`scripts/run_tests.sh`) runs `scripts/make_results.py --check` after the tests and fails when this "
        "file differs from what they recorded. Values have 3 significant digits (round-off differences between "
        "CPUs do not reach them); *round-off* marks a quantity at round-off (a drift, a residual, a solver's "
        "tolerance), whose digits change with the CPU's vector unit and the compiler, and *wall time* a time measured "
        "on the clock, which varies with the machine's load: for both the table shows only that it meets its bound, "
        "the test prints it. Relative quantities marked % are fractions times 100. CTest runs "
        "each test with OMP_NUM_THREADS=1. A test records with tests/support/results_record.hpp.",
        "",
        f"{len(records)} numbers, {n_met} meeting their targets.",
        "",
    ]
    for key, title, sources in SECTIONS + [(k, k, "") for k in unknown]:
        if key not in sections:
            continue
        out += [f"## {title}", ""]
        if sources:
            out += [f"Recorded by {sources}.", ""]
        out += table(sections[key]) + [""]

    out += [
        "## Reference sizes and benchmarks (not regenerated in CI)",
        "",
        "These take minutes to hours, or measure the machine: they are not run by CTest, and their numbers are "
        "quoted in the docs with the command and the machine that gave them.",
        "",
        "Test cases tagged [slow] (run one with `build/bin/<executable> \"<name>\"`; they record into "
        "build/results/reference/, which `scripts/make_results.py --refresh-reference` merges into "
        "docs/results/reference.jsonl, shown below):",
        "",
    ]
    out += [f"- `build/bin/{executable} \"{name}\"`" for executable, name in slow_test_cases()]
    out += ["", "Scripts:", ""]
    out += [f"- `{command}`: {what}" for command, what in REFERENCE_SCRIPTS]
    out += [""]
    if reference_records:
        out += ["Recorded by the [slow] test cases (docs/results/reference.jsonl, as committed):", ""]
        out += table(reference_records.values())
        out += [""]
    else:
        out += ["No [slow] test case's records are committed yet (docs/results/reference.jsonl).", ""]
    return "\n".join(out)


def committed_keys(text):
    """The keys of the CI-sized rows of a committed table (the reference section excluded)."""
    ci_part = text.split("## Reference sizes and benchmarks", 1)[0]
    return set(re.findall(r"<br>`([^`]+)` \|", ci_part))


def refresh_reference(records_dir, reference_file):
    """Replaces, in reference_file, the records of every [slow] test case that recorded in records_dir/reference."""
    fresh = read_records((records_dir / "reference").glob("*.jsonl"))
    if not fresh:
        raise RecordError(f"no records in {records_dir / 'reference'}: run a [slow] test case first")
    kept = read_records([reference_file]) if reference_file.exists() else {}
    rerun = {r["test"] for r in fresh.values()}
    merged = {k: r for k, r in kept.items() if r["test"] not in rerun}
    for key, record in fresh.items():
        if key in merged:
            raise RecordError(f"key '{key}' recorded by '{record['test']}' and '{merged[key]['test']}'")
        merged[key] = record
    reference_file.parent.mkdir(parents=True, exist_ok=True)
    reference_file.write_text("".join(json.dumps(merged[k], ensure_ascii=False, sort_keys=True) + "\n"
                                      for k in sorted(merged, key=natural_key)), encoding="utf-8")
    print(f"make_results.py: {len(fresh)} records of {len(rerun)} [slow] test case(s) merged into {reference_file}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--records", type=pathlib.Path, default=ROOT / "build" / "results",
                        help="the directory of the tests' records (default build/results)")
    parser.add_argument("--output", type=pathlib.Path, default=ROOT / "docs" / "RESULTS.md",
                        help="the table (default docs/RESULTS.md)")
    parser.add_argument("--reference", type=pathlib.Path, default=ROOT / "docs" / "results" / "reference.jsonl",
                        help="the committed records of the [slow] test cases (default docs/results/reference.jsonl)")
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--check", action="store_true",
                      help="regenerate in memory; exit 1 with a diff if the table differs or misses records")
    mode.add_argument("--refresh-reference", action="store_true",
                      help="merge the [slow] test cases' records (RECORDS/reference/) into the reference file")
    args = parser.parse_args()
    try:
        if args.refresh_reference:
            refresh_reference(args.records, args.reference)
            return 0
        records = read_records(args.records.glob("*.jsonl")) if args.records.is_dir() else {}
        reference_records = read_records([args.reference]) if args.reference.exists() else {}
    except RecordError as error:
        print(f"make_results.py: {error}", file=sys.stderr)
        return 1
    if not records:
        print(f"make_results.py: no records in {args.records}: run the tests first "
              "(ctest --test-dir build)", file=sys.stderr)
        return 1
    text = render(records, reference_records)
    if not args.check:
        args.output.write_text(text, encoding="utf-8")
        print(f"make_results.py: {len(records)} numbers written to {args.output}")
        return 0

    committed = args.output.read_text(encoding="utf-8") if args.output.exists() else ""
    failed = False
    missing = sorted(committed_keys(committed) - set(records), key=natural_key)
    if missing:
        failed = True
        print(f"make_results.py --check: {len(missing)} row(s) of {args.output} have no record in {args.records} "
              "(a test that stopped recording, failed before recording, or did not run):", file=sys.stderr)
        for key in missing:
            print(f"  {key}", file=sys.stderr)
    if text != committed:
        failed = True
        print(f"make_results.py --check: {args.output} differs from what the tests recorded; regenerate it with "
              "/usr/bin/python3 scripts/make_results.py and commit it:", file=sys.stderr)
        sys.stderr.writelines(difflib.unified_diff(committed.splitlines(keepends=True), text.splitlines(keepends=True),
                                                   f"{args.output} (committed)", f"{args.output} (regenerated)"))
    if failed:
        return 1
    print(f"make_results.py --check: {args.output} matches the {len(records)} records")
    return 0


if __name__ == "__main__":
    sys.exit(main())
