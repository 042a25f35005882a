"""Write the outputs shown in the docs from a real run, so they cannot drift.

Every ``$ sbaes ...`` line of a fenced block in the given docs is run (from ``--cwd``,
where ``runs/<experiment>/`` holds the run the docs speak of: the one ``make demo``
makes) and the lines after it, up to the next ``$`` line or the end of the block, are
replaced by what it printed (at most ``--lines`` lines, then ``...``). ``$ echo $?``
gets the previous command's exit status. Run it after a change of output:

    .venv/bin/python bench/doc_outputs.py --cwd . docs/cli.md

``--check`` only reports the blocks that differ (exit status 1 if any).
"""
from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

FENCE = re.compile(r"^```[^\n]*\n(.*?)^```", re.S | re.M)


def run(command: str, cwd: Path) -> tuple[int, list[str]]:
    """Run one shown command (``sbaes`` is this interpreter's; a pipe goes through a shell)."""
    python = sys.executable
    shell = command.replace("sbaes ", f"{python} -m sbaes ", 1).replace("| python ", f"| {python} ")
    proc = subprocess.run(shell, shell=True, cwd=cwd, capture_output=True, text=True, timeout=1800)
    return proc.returncode, proc.stdout.rstrip("\n").splitlines()


def regenerate(block: str, cwd: Path, max_lines: int) -> str:
    out, code = [], None
    for line in block.splitlines():
        if line.startswith("$ "):
            out.append(line)
            command = line[2:]
            if command.strip() == "echo $?":
                out.append(str(code))
                continue
            code, printed = run(command, cwd)
            if len(printed) > max_lines:
                printed = printed[:max_lines - 1] + ["    ..."]
            out.extend(printed)
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("docs", nargs="+", type=Path, help="markdown files to update")
    parser.add_argument("--cwd", type=Path, default=Path("."),
                        help="where to run the commands (holds runs/<experiment>/)")
    parser.add_argument("--lines", type=int, default=24, help="most output lines shown per command")
    parser.add_argument("--check", action="store_true", help="report differences, change nothing")
    args = parser.parse_args(argv)
    differ = 0
    for path in args.docs:
        text = path.read_text(encoding="utf-8")

        def replace(match: re.Match) -> str:
            nonlocal differ
            body = match.group(1)
            if not body.startswith("$ sbaes"):
                return match.group(0)
            new = regenerate(body, args.cwd, args.lines)
            if new != body:
                differ += 1
                print(f"{path}: block at '{body.splitlines()[0]}' {'differs' if args.check else 'updated'}",
                      file=sys.stderr)
            return match.group(0).replace(body, new)

        updated = FENCE.sub(replace, text)
        if not args.check and updated != text:
            path.write_text(updated, encoding="utf-8")
    return 1 if args.check and differ else 0


if __name__ == "__main__":
    sys.exit(main())
