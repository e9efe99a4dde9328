#!/usr/bin/env python3
"""Combine split runs of the `noise_consistency` example (issue 3, must-show 2).

Each run (`FIRST=k ... noise_consistency -- M N`, written to a log file) prints one line per
subject with the sums of squares of its actual errors and predicted standard deviations; the
ratio over the whole set is sqrt(sum err^2 / sum sd^2), exactly what one unsplit run prints.

    python3 bench/noise_consistency_merge.py [--source posterior|given|estimated] LOG [LOG ...]

Standard library only. Exit 2 with a message naming the file and line on bad input: no
subject line found, a subject present twice, a line whose numbers do not parse.
"""

import argparse
import math
import re
import sys

LINE = re.compile(r"^subject (\d+): \S+ after ")


def sums(line, source):
    m = re.search(
        rf"σ {source} [0-9.]+ mm: RMS dir err/sd \S+, pos err/sd \S+ \(sums of squares: "
        r"dir err (\S+), sd (\S+), pos err (\S+), sd (\S+)\)",
        line,
    )
    return None if m is None else [float(x) for x in m.groups()]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--source", default="posterior", choices=["posterior", "given", "estimated"])
    ap.add_argument("logs", nargs="+")
    args = ap.parse_args()
    total = [0.0] * 4
    seen = {}
    for path in args.logs:
        try:
            lines = open(path, encoding="utf-8").read().splitlines()
        except OSError as e:
            print(f"{path}: cannot read: {e}", file=sys.stderr)
            sys.exit(2)
        for no, line in enumerate(lines, 1):
            head = LINE.match(line)
            if head is None:
                continue
            subject = int(head.group(1))
            try:
                v = sums(line, args.source)
            except ValueError as e:
                print(f"{path}:{no}: subject {subject}: {e}", file=sys.stderr)
                sys.exit(2)
            if v is None:
                print(f"{path}:{no}: subject {subject}: no σ {args.source} sums of squares "
                      "(a run from before the example printed them, or without PRIOR)", file=sys.stderr)
                sys.exit(2)
            if subject in seen:
                print(f"{path}:{no}: subject {subject} already in {seen[subject]}", file=sys.stderr)
                sys.exit(2)
            seen[subject] = f"{path}:{no}"
            total = [t + x for t, x in zip(total, v)]
    if not seen:
        print(f"no subject lines in {', '.join(args.logs)}", file=sys.stderr)
        sys.exit(2)
    print(f"{len(seen)} subjects {sorted(seen)}: σ {args.source}: "
          f"direction ratio {math.sqrt(total[0] / total[1]):.2f}, "
          f"position ratio {math.sqrt(total[2] / total[3]):.2f}")


if __name__ == "__main__":
    main()
