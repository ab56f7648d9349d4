"""Put the tables the benchmark scripts printed into docs/benchmarks.md (``make bench`` runs it).

Run: ``python benchmarks/splice_doc.py OUT_DIR [DOC]``: for every ``OUT_DIR/bench_<name>.py.md``
(the standard output of ``benchmarks/bench_<name>.py``), the block of the document between

    <!-- make bench: bench_<name>.py -->
    ...
    <!-- end: bench_<name>.py -->

is replaced by that output, headed by the date and the machine of the run (an output without
markdown tables, a fixed-width one, goes into a text block); a script without a block in the
document gets a new section at the end. The prose around the blocks is kept. Scripts that did
not run (no output file) keep their last tables.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import re
import sys
from pathlib import Path

DOC = Path(__file__).resolve().parents[1] / "docs" / "benchmarks.md"
BLOCK = re.compile(r"<!-- make bench: (bench_\w+\.py) -->\n(.*?)<!-- end: \1 -->\n", re.S)


def begin(script: str) -> str:
    return f"<!-- make bench: {script} -->\n"


def end(script: str) -> str:
    return f"<!-- end: {script} -->\n"


def blocks(text: str) -> dict[str, str]:
    """The generated block of each script in the document, by script name."""
    return {m[1]: m[2] for m in BLOCK.finditer(text)}


def run_header() -> str:
    """When and where the run was made (a script that measures the load prints it itself)."""
    return (
        f"*`make bench` on {datetime.date.today().isoformat()}: {platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}.*\n\n"
    )


def as_markdown(output: str) -> str:
    """A script's output as markdown: as it is when it has markdown tables, else a text block."""
    text = output.strip("\n")
    if any(line.startswith("|") for line in text.splitlines()):
        return text + "\n"
    return f"```text\n{text}\n```\n"


def splice(text: str, outputs: dict[str, str], header: str) -> str:
    """``text`` with the block of every script in ``outputs`` replaced by ``header`` and its output."""

    def replace(m: re.Match) -> str:
        script = m[1]
        if script not in outputs:
            return m[0]
        return begin(script) + header + as_markdown(outputs[script]) + end(script)

    out = BLOCK.sub(replace, text)
    for script in sorted(set(outputs) - set(blocks(text))):
        out = out.rstrip() + f"\n\n## `benchmarks/{script}`\n\n" + begin(script) + header
        out += as_markdown(outputs[script]) + end(script)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out_dir", type=Path, help="folder with bench_<name>.py.md files (the scripts' output)")
    ap.add_argument("doc", type=Path, nargs="?", default=DOC, help="the document (default docs/benchmarks.md)")
    args = ap.parse_args(argv)
    outputs = {p.name[: -len(".md")]: p.read_text(encoding="utf-8") for p in sorted(args.out_dir.glob("bench_*.py.md"))}
    if not outputs:
        print(f"no bench_*.py.md in {args.out_dir}", file=sys.stderr)
        return 2
    args.doc.write_text(splice(args.doc.read_text(encoding="utf-8"), outputs, run_header()), encoding="utf-8")
    print(f"wrote {args.doc} ({', '.join(sorted(outputs))})", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
