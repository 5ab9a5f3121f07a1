#!/usr/bin/python3
"""CTest of scripts/make_results.py: the table it writes passes --check, and --check fails when a value changes
at the table's 3 digits, when a row's record is missing, when there are no records and when a key is recorded
twice; a change below 3 digits does not fail it. Runs the script on records written here, in a temporary
directory. Standard library only."""

import json
import pathlib
import subprocess
import sys
import tempfile

SCRIPT = pathlib.Path(__file__).resolve().parents[2] / "scripts" / "make_results.py"


def record(key, value, test, relation="<=", target=0.02, unit="fraction", shown="value"):
    return {"key": key, "value": value, "relation": relation, "target": target, "met": value <= target,
            "unit": unit, "shown": shown, "description": f"the number {key}", "test": test}


def write(directory, name, records):
    directory.mkdir(parents=True, exist_ok=True)
    (directory / name).write_text("".join(json.dumps(r) + "\n" for r in records), encoding="utf-8")


def run(records, output, *options):
    return subprocess.run([sys.executable, str(SCRIPT), "--records", str(records), "--output", str(output),
                           "--reference", str(output.parent / "no_reference.jsonl"), *options],
                          capture_output=True, text=True)


def expect(result, code, phrase, what):
    if result.returncode != code or phrase not in result.stdout + result.stderr:
        print(f"FAILED: {what}: exit {result.returncode} (expected {code}), output without '{phrase}':\n"
              f"{result.stdout}{result.stderr}")
        sys.exit(1)
    print(f"ok: {what}")


def main():
    with tempfile.TemporaryDirectory(prefix="test_make_results.") as temporary:
        root = pathlib.Path(temporary)
        records, table = root / "records", root / "RESULTS.md"
        first = [record("coupled_lamb.small.x1000.vs_monolithic.uz", 0.0026123, "a coupled test"),
                 record("coupled_lamb.small.drift", 1.2e-18, "a coupled test", "<", 1e-15, "m", "round_off")]
        second = [record("sem.lamb_small.x500.vs_lamb.uz", 0.0031, "an SEM test 'quoted'")]
        write(records, "a.jsonl", first)
        write(records, "b.jsonl", second)
        expect(run(records, table), 0, "3 numbers written", "writes the table")
        text = table.read_text(encoding="utf-8")
        for shown in ["0.261 %", "round-off", "0.310 %", "ctest --test-dir build -R '^an SEM test .quoted.$'"]:
            if shown not in text:
                print(f"FAILED: the table does not show '{shown}':\n{text}")
                sys.exit(1)
        expect(run(records, table, "--check"), 0, "matches the 3 records", "--check passes on its own table")

        first[0]["value"] = 0.00261249  # the same at 3 significant digits
        write(records, "a.jsonl", first)
        expect(run(records, table, "--check"), 0, "matches", "--check ignores a change below 3 digits")

        first[0]["value"] = 0.0027  # a tampered value
        write(records, "a.jsonl", first)
        expect(run(records, table, "--check"), 1, "+| the number coupled_lamb.small.x1000.vs_monolithic.uz",
               "--check fails with a diff on a changed value")
        first[0]["value"] = 0.0026123

        write(records, "a.jsonl", first[1:])  # a test that stopped recording one number
        expect(run(records, table, "--check"), 1, "coupled_lamb.small.x1000.vs_monolithic.uz",
               "--check names a row without a record")

        (records / "a.jsonl").unlink()
        (records / "b.jsonl").unlink()
        expect(run(records, table, "--check"), 1, "no records", "--check fails without records")

        write(records, "a.jsonl", first)
        write(records, "b.jsonl", second + [first[0]])
        expect(run(records, table, "--check"), 1, "recorded twice", "--check fails on a key recorded twice")
    return 0


if __name__ == "__main__":
    sys.exit(main())
