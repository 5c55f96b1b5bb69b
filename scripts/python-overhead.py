"""The cost of calling `run` from Python against the CLI (issue 28: at most 5% at the default
scene), best of R runs of each, interleaved, on the same machine.

usage: python scripts/python-overhead.py [--bin target/release/granhcs-gpu] [--repeats 5] [-- ARGS]

ARGS are `run`'s flags for both (default: none, the default scene). The CLI is timed as a
process (its start included, nothing written); Python twice: as the `granhcs.run(...)` call in a
running interpreter (the import done once before) and as a whole `python -c "import granhcs;
granhcs.run(...)"` process (the interpreter's start and the import included), progress bar off.
Prints one JSON line.
"""

import argparse
import json
import subprocess
import sys
import time


def main():
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--bin", default="target/release/granhcs-gpu")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("args", nargs="*")
    a = p.parse_args()
    import granhcs  # after the arguments, so that --help needs no installed package
    kwargs = {}
    it = iter(a.args)
    for flag in it:
        kwargs[flag.lstrip("-").replace("-", "_")] = next(it)
    cli, py, proc = [], [], []
    script = f"import granhcs; granhcs.run(progress=False, **{kwargs!r})"
    for _ in range(a.repeats):
        t = time.perf_counter()
        subprocess.run([sys.executable, "-c", script], check=True, capture_output=True)
        proc.append(time.perf_counter() - t)
        t = time.perf_counter()
        subprocess.run([a.bin, "run", *a.args], check=True, capture_output=True)
        cli.append(time.perf_counter() - t)
        t = time.perf_counter()
        r = granhcs.run(progress=False, **kwargs)
        py.append(time.perf_counter() - t)
    out = {
        "args": a.args,
        "engine": r.engine,
        "n": r.n,
        "cpp": r.cpp_reached,
        "cli_best_s": min(cli),
        "python_best_s": min(py),
        "overhead_pct": 100 * (min(py) / min(cli) - 1),
        "python_process_best_s": min(proc),
        "process_overhead_pct": 100 * (min(proc) / min(cli) - 1),
        "cli_s": cli,
        "python_s": py,
        "python_process_s": proc,
    }
    print(json.dumps(out))


if __name__ == "__main__":
    sys.exit(main())
