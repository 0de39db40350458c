"""Sum JUnit XML files (ctest, pytest) into one closing line: 'tests: N passed, N failed, N skipped'."""

from __future__ import annotations

import sys
import xml.etree.ElementTree as ET


def count(path: str) -> tuple[int, int, int]:
    root = ET.parse(path).getroot()
    suites = [root] if root.tag == "testsuite" else root.iter("testsuite")
    total = failed = skipped = 0
    for s in suites:
        total += int(s.get("tests", 0))
        failed += int(s.get("failures", 0)) + int(s.get("errors", 0))
        skipped += int(s.get("skipped", 0) or s.get("disabled", 0))
    return total - failed - skipped, failed, skipped


def main(paths: list[str]) -> int:
    passed = failed = skipped = 0
    for p in paths:
        try:
            a, b, c = count(p)
        except (OSError, ET.ParseError) as exc:
            print(f"{p}: unreadable ({exc})")
            failed += 1
            continue
        print(f"{p}: {a} passed, {b} failed, {c} skipped")
        passed, failed, skipped = passed + a, failed + b, skipped + c
    print(f"tests: {passed} passed, {failed} failed, {skipped} skipped")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
