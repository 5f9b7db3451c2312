"""Self time of each compiled kernel in a whole run, sampled by Linux ``perf``.

    .venv/bin/python benchmarks/perf_profile.py                  # the default run
    .venv/bin/python benchmarks/perf_profile.py --preset fine --set limits.max_steps=100000
    .venv/bin/python benchmarks/perf_profile.py --top 40 --json perf.json

``profile_step.py`` times the kernels' public parts in isolation; this
script samples a real run instead, so it also sees what the parts leave out
(the deposits, the swept area, the cache misses of a real step) and what
numba inlines. numba's compiled code has no symbols that ``perf`` can read,
so the script compiles the run's kernels afresh into a temporary cache
(loaded from numba's on-disk cache they would carry no symbol table), looks
up the address of every function of the run loop's LLVM module, writes them
to ``/tmp/perf-PID.map`` (the file ``perf report`` reads for JIT code), then
runs ``perf record -p PID`` around ``Simulation.step`` only (compiling and
start-up excluded). Printed: the share of the samples of each function,
numba's mangled names shortened to ``module.function``; functions that
numba inlined (``inline="always"``) count in their caller. Needs ``perf``
on the PATH and ``kernel.perf_event_paranoid`` <= 2 (it samples the CPU
clock; no hardware counters are needed, so it works in a VM).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path


def _short(symbol: str) -> str:
    """``_ZN18frictional_fingers7kernels8deposits7depositB3v42...`` -> ``deposits.deposit``."""
    parts = []
    rest = symbol[3:] if symbol.startswith("_ZN") else ""
    while rest[:1].isdigit():
        n = int(re.match(r"\d+", rest).group())
        digits = len(str(n))
        parts.append(rest[digits : digits + n])
        rest = rest[digits + n :]
    if not parts:
        return symbol
    parts = [p for p in parts if p not in ("frictional_fingers", "kernels")]
    return ".".join(parts)


def _write_perf_map(dispatcher) -> int:
    """Addresses of every function compiled into ``dispatcher``'s libraries."""
    rows = []
    for cres in dispatcher.overloads.values():
        library = cres.library
        for fn in library._final_module.functions:
            if fn.is_declaration:
                continue
            address = library.get_pointer_to_function(fn.name)
            if address:
                rows.append((address, fn.name))
    rows.sort()
    if not rows:
        raise SystemExit("no compiled functions found: was the kernel loaded from a cache?")
    ends = [a for a, _ in rows[1:]] + [rows[-1][0] + 4096]
    with open(f"/tmp/perf-{os.getpid()}.map", "w") as f:
        for (address, name), end in zip(rows, ends, strict=True):
            f.write(f"{address:x} {end - address:x} {name}\n")
    return len(rows)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--preset", default=None)
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--top", type=int, default=25, help="functions to print")
    p.add_argument("--json", type=Path, default=None, help="write the shares here")
    args = p.parse_args(argv)
    if shutil.which("perf") is None:
        print("perf_profile: no `perf` on the PATH (linux-perf / linux-tools)", file=sys.stderr)
        return 2
    # a fresh numba cache, so that the kernels are compiled (with their symbols)
    cache = tempfile.mkdtemp(prefix="fingers-perf-cache-")
    os.environ["NUMBA_CACHE_DIR"] = cache
    from frictional_fingers import Config, Simulation
    from frictional_fingers.config import parse_assignments
    from frictional_fingers.kernels import loop

    overrides = parse_assignments(args.set) if args.set else {}
    config = Config.build(preset=args.preset, **overrides)
    t0 = time.perf_counter()
    sim = Simulation(config)  # compiles the run loop and everything it calls
    print(f"compiled in {time.perf_counter() - t0:.0f} s; {_write_perf_map(loop.run)} functions")
    data = Path(cache) / "perf.data"
    perf = subprocess.Popen(
        ["perf", "record", "-q", "-p", str(os.getpid()), "-o", str(data)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    time.sleep(0.5)  # perf attaches
    t0 = time.thread_time()
    sim.step(10**12)
    cpu = time.thread_time() - t0
    perf.send_signal(signal.SIGINT)
    _, err = perf.communicate(timeout=60)
    if not data.exists():
        print(f"perf_profile: perf recorded nothing: {err.decode().strip()}", file=sys.stderr)
        return 2
    report = subprocess.run(
        ["perf", "report", "-i", str(data), "--no-children", "--sort", "sym", "-F", "sample,sym"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    samples: Counter[str] = Counter()
    for line in report.splitlines():
        m = re.match(r"\s*(\d+)\s+\[[.k]\]\s+(\S+)", line)
        if m:
            samples[_short(m.group(2))] += int(m.group(1))
    total = sum(samples.values())
    steps = sim.steps
    print(
        f"{steps:,} steps, {cpu:.2f} s of CPU in step ({1e6 * cpu / steps:.2f} us a step), "
        f"{total:,} samples"
    )
    print(f"{'share':>7}  {'us/step':>7}  function")
    rows = []
    for name, n in samples.most_common(args.top):
        share = n / total
        rows.append({"function": name, "share": share, "us_per_step": 1e6 * cpu * share / steps})
        print(f"{100 * share:6.1f}%  {rows[-1]['us_per_step']:7.2f}  {name}")
    if args.json:
        args.json.write_text(json.dumps({"steps": steps, "cpu_s": cpu, "rows": rows}, indent=1))
    shutil.rmtree(cache, ignore_errors=True)
    os.unlink(f"/tmp/perf-{os.getpid()}.map")
    return 0


if __name__ == "__main__":
    sys.exit(main())
