"""Do hmpc's outputs depend on the machine's numerical kernels?  Run the regression digests
under several kernel choices of one machine and compare them with each other.

    python benchmarks/blas_independence.py                  # the 30 short cases
    python benchmarks/blas_independence.py --full           # also the 24 full-length runs
    python benchmarks/blas_independence.py --json benchmarks/results-blas.json
    python benchmarks/blas_independence.py --set numerics.kernels=numba   # the same, compiled

Each environment below is a fresh process with one variable set (the script never sets them
in its own process, and no test or CI run sets them):

- ``OPENBLAS_CORETYPE``: the OpenBLAS kernel set numpy's bundled OpenBLAS uses (Haswell
  fuses multiply-add, Sandybridge and Nehalem do not, Prescott is plain SSE2), and
  ``OPENBLAS_L2_SIZE``, as shared machines set them (issue 27);
- ``NPY_DISABLE_CPU_FEATURES``: numpy's own SIMD loops without AVX2, FMA3 and AVX512
  (the element-wise and reduction loops numpy dispatches at run time);
- ``GLIBC_TUNABLES``: glibc's libm without its FMA and AVX2 variants (``exp``, ``log``,
  ``sin``, ``atan``... are chosen by CPU feature), the scalar math of ``math`` and numba.

A kernel set the CPU cannot run is skipped (OpenBLAS falls back, or the process dies with
SIGILL).  Every environment should give the same digests as the plain process.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

ENVIRONMENTS: dict[str, dict[str, str]] = {
    "plain": {},
    "openblas-haswell": {"OPENBLAS_CORETYPE": "Haswell", "OPENBLAS_L2_SIZE": "262144"},
    "openblas-sandybridge": {"OPENBLAS_CORETYPE": "Sandybridge"},
    "openblas-nehalem": {"OPENBLAS_CORETYPE": "Nehalem"},
    "openblas-prescott": {"OPENBLAS_CORETYPE": "Prescott"},
    "openblas-skylakex": {"OPENBLAS_CORETYPE": "SkylakeX"},
    "numpy-baseline-simd": {"NPY_DISABLE_CPU_FEATURES": "AVX512_SPR AVX512_ICL AVX512_SKX "
                            "AVX512_CLX AVX512_CNL AVX512F AVX512CD AVX2 FMA3 F16C AVX"},
    "glibc-no-fma": {"GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA,-AVX512F"},
}

_CHILD = """
import json, sys
sys.path.insert(0, {here!r})
import digests as D
from concurrent.futures import ProcessPoolExecutor
full = {full!r}
todo = {{k: (name, {{**ov, **{extra!r}}}) for k, (name, ov) in D.cases(full).items()}}
ref = json.loads(D.REFERENCE.read_text())
jobs = [(k, c, ref["cases"].get(k, {{}}).get("summary_keys")) for k, c in todo.items()]
with ProcessPoolExecutor({workers}) as pool:
    out = {{key: d for key, d, _ in pool.map(D._one, jobs)}}
json.dump(out, open({path!r}, "w"), sort_keys=True)
"""

_PROBE = """
import ctypes, glob, os, numpy
lib = glob.glob(os.path.join(os.path.dirname(numpy.__file__), "..", "numpy.libs", "*openblas*"))
name = "none"
if lib:
    dll = ctypes.CDLL(lib[0])
    for sym in ("scipy_openblas_get_corename64_", "openblas_get_corename64_",
                "openblas_get_corename"):
        f = getattr(dll, sym, None)
        if f is not None:
            f.restype = ctypes.c_char_p
            name = f().decode()
            break
a = numpy.random.default_rng(0).normal(size=(64, 64))
(a @ a).sum()  # dies with SIGILL where the kernel set needs instructions this CPU lacks
print(name)
"""


def _env(extra: dict[str, str]) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("OPENBLAS_", "NPY_DISABLE_CPU", "GLIBC_TUNABLES"))}
    env.update(extra)
    return env


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--full", action="store_true", help="also the full-length runs")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--only", nargs="*", help="environment names (default: all)")
    p.add_argument("--json", type=Path, help="write the record here")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="a scenario override for every case (a JSON value, else a string)")
    a = p.parse_args(argv)
    names = a.only or list(ENVIRONMENTS)
    extra: dict[str, object] = {}
    for item in a.set:
        key, _, value = item.partition("=")
        try:
            extra[key] = json.loads(value)
        except json.JSONDecodeError:
            extra[key] = value
    results: dict[str, dict[str, dict[str, str]]] = {}
    record: dict[str, object] = {"full": a.full, "overrides": extra, "environments": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            env = _env(ENVIRONMENTS[name])
            probe = subprocess.run([sys.executable, "-c", _PROBE], env=env,
                                   capture_output=True, text=True)
            if probe.returncode != 0:
                print(f"{name:22s} skipped: this CPU cannot run it (exit {probe.returncode})")
                record["environments"][name] = {"skipped": True}  # type: ignore[index]
                continue
            core = probe.stdout.strip()
            path = str(Path(tmp) / f"{name}.json")
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-c", _CHILD.format(
                here=str(HERE), full=a.full, workers=a.workers, path=path, extra=extra)],
                env=env,
                check=True)
            results[name] = json.loads(Path(path).read_text())
            base = results.get("plain", results[name])
            same = sum(results[name][k] == base.get(k) for k in results[name])
            print(f"{name:22s} OpenBLAS core {core:12s} {same} of {len(results[name])} cases "
                  f"as the plain process  ({time.perf_counter() - t0:.0f} s)")
            record["environments"][name] = {  # type: ignore[index]
                "env": ENVIRONMENTS[name], "openblas_core": core, "cases": len(results[name]),
                "same_as_plain": same}
    if a.json:
        a.json.write_text(json.dumps(record, indent=1) + "\n")
    base = results.get("plain")
    bad = [n for n, r in results.items() if base is not None and r != base]
    print("all environments agree" if not bad else f"differ from the plain process: {bad}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
