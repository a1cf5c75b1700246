#!/usr/bin/env python3
"""Heap allocations per call of a measured function, from a callgrind profile.

Counts the calls into glibc's `malloc`, `calloc`, `realloc` and the aligned
allocators `posix_memalign`, `aligned_alloc` and `memalign` (every Rust
allocation ends in one of them; an alignment above 16 bytes, as faer's
matrices ask, takes `posix_memalign`) recorded in a callgrind output file,
and divides by the number of calls measured. Usage, for the navigation step:

    valgrind --tool=callgrind --callgrind-out-file=/tmp/nav.cg \\
        --dump-before='*nav_steps::steps*' \\
        target/release/examples/nav_steps cei 20
    python3 xtask/scripts/callgrind_allocs.py /tmp/nav.cg 20

Callgrind counts calls over the whole run even where `--collect-atstart=no`
and `--toggle-collect` stop the instruction counts, so a toggled profile
charges the map's generation to the steps. `--dump-before` writes the run
up to the first step to `/tmp/nav.cg.1` and leaves in `/tmp/nav.cg` only
the steps and the few instructions after them (`main`'s print). The
toggled profile stays the one for instruction totals.

It reads `callgrind_annotate --tree=caller --threshold=100` (valgrind's own
tool) and prints, per allocator function, the calls per step and their sum.
"""

import re
import subprocess
import sys


def allocator_calls(profile: str) -> dict[str, int]:
    tree = subprocess.run(
        ["callgrind_annotate", "--tree=caller", "--threshold=100", profile],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    calls: dict[str, int] = {}
    # one block per function: its callers ("<" lines, with call counts),
    # then the function itself ("*" line)
    for block in tree.split("\n\n"):
        lines = block.strip("\n").split("\n")
        own = [line for line in lines if "*  " in line]
        if not own:
            continue
        name = re.search(r"malloc\.c:(malloc|calloc|realloc|posix_memalign|aligned_alloc|memalign) ", own[0])
        if not name:
            continue
        for line in lines:
            if "<" in line and (count := re.search(r"\(([0-9,]+)x\)", line)):
                key = name.group(1)
                calls[key] = calls.get(key, 0) + int(count.group(1).replace(",", ""))
    return calls


def main() -> None:
    if len(sys.argv) != 3:
        sys.exit("usage: callgrind_allocs.py CALLGRIND_OUT CALLS")
    calls = allocator_calls(sys.argv[1])
    per = int(sys.argv[2])
    for key in ("malloc", "calloc", "realloc", "posix_memalign", "aligned_alloc", "memalign"):
        print(f"{key}: {calls.get(key, 0) / per:.1f} per call")
    print(f"total: {sum(calls.values()) / per:.1f} per call")


if __name__ == "__main__":
    main()
