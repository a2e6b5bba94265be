"""Memory, file descriptors and temporary folders over many FMU instance cycles.

For each FMU, one fresh process runs ``--cycles`` times (default 1000)::

    fmi2Instantiate, fmi2SetupExperiment, fmi2Enter/ExitInitializationMode,
    fmi2DoStep x --steps (default 10), fmi2Terminate, fmi2FreeInstance

through fmpy's ``FMU2Slave`` and prints, per FMU:

- the growth of the resident set (VmRSS of /proc/self/status) per cycle after a warm-up
  of ``--warmup`` cycles (default 50): the least-squares slope over the cycles after the
  warm-up, and (end - start)/cycles; goal: below 4 KiB per cycle;
- open file descriptors (/proc/self/fd) before the FMU is extracted and after the last
  cycle, once everything is closed and removed;
- temporary folders left: each process gets a new empty folder as its /tmp (its own mount
  namespace where ``unshare -m`` is allowed, else TMPDIR), so that everything it creates
  there (fmpy's extraction folders, anything the FMU makes) is seen, whatever else runs on
  the machine; after the run it must be empty again (the extraction folders this script
  creates are removed);
- diagnostics: entries added to ``sys.path`` and Python objects added per cycle, and the
  time per cycle.

Modes (``--mode``): ``instance`` (default: one extraction, the library loaded once,
instances created and freed with fmi2Instantiate/fmi2FreeInstance, as a co-simulation
master does), ``library`` (a new ``FMU2Slave`` per cycle: the library is loaded and
unloaded every cycle, as fmpy's ``freeInstance`` does), ``extract`` (as ``library``, and
a new extraction folder per cycle, removed after it, as ``simulate_fmu`` does).

Usage::

    python benchmarks/instance_cycles.py [--cycles 1000] [--warmup 50] [--steps 10]
        [--mode instance|library|extract|all] [--fmu GallopingLine Tower WindGust | --fmu X.fmu]
        [--fmu-dir DIR] [--json]

The FMUs are built into a temporary folder from the working tree unless ``--fmu-dir``
holds them. Tests: ``tests/test_instance_cycles.py`` runs a short version (200 cycles).
"""
from __future__ import annotations

import argparse
import gc
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
NAMES = ("GallopingLine", "Tower", "WindGust")
GOAL_KIB_PER_CYCLE = 4.0
MODES = ("instance", "library", "extract")


# --------------------------------------------------------------------------------------
# the child: one FMU, one process
# --------------------------------------------------------------------------------------
def rss_kib() -> int:
    """Resident set size of this process [KiB] (VmRSS of /proc/self/status)."""
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    raise RuntimeError("no VmRSS in /proc/self/status")


def open_fds() -> int:
    return len(os.listdir("/proc/self/fd"))


def slope(xs, ys) -> float:
    """Least-squares slope of ys over xs."""
    n = len(xs)
    mx, my = sum(xs) / n, sum(ys) / n
    sxx = sum((x - mx) ** 2 for x in xs)
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx if sxx else 0.0


def run_cycles(fmu_path: str, cycles: int, warmup: int, steps: int, mode: str,
               step: float = 0.01) -> dict:
    """The cycles in this process; the measurements as a dict."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    if mode not in MODES:
        raise ValueError(f"mode {mode!r}: must be one of {MODES}")
    tmp = Path(tempfile.gettempdir())
    tmp_before = set(os.listdir(tmp))
    fds_before = open_fds()
    md = read_model_description(fmu_path)
    identifier = md.coSimulation.modelIdentifier
    unzipdir = extract(fmu_path) if mode != "extract" else None

    def new_slave(folder):
        return FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=identifier,
                         instanceName="cycle")

    slave = new_slave(unzipdir) if mode == "instance" else None
    samples, paths, objects = [], [], []
    t_start = None
    for i in range(cycles):
        if i == warmup:
            gc.collect()
            t_start = time.perf_counter()
        folder = extract(fmu_path) if mode == "extract" else unzipdir
        fmu = slave if mode == "instance" else new_slave(folder)
        fmu.instantiate(loggingOn=False)
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        for k in range(steps):
            fmu.doStep(currentCommunicationPoint=k * step, communicationStepSize=step)
        fmu.terminate()
        if mode == "instance":
            fmu.fmi2FreeInstance(fmu.component)   # the library stays loaded
        else:
            fmu.freeInstance()                    # fmpy: free, then unload the library
        if mode == "extract":
            shutil.rmtree(folder, ignore_errors=True)
        if i >= warmup:
            samples.append(rss_kib())
            paths.append(len(sys.path))
            if (i - warmup) % 50 == 0 or i == cycles - 1:
                objects.append((i, len(gc.get_objects())))
    gc.collect()
    elapsed = time.perf_counter() - t_start if t_start is not None else float("nan")
    rss_end = rss_kib()
    if slave is not None:
        slave.freeLibrary()
    if unzipdir is not None:
        shutil.rmtree(unzipdir, ignore_errors=True)
    measured = len(samples)
    xs = list(range(measured))
    left = sorted(set(os.listdir(tmp)) - tmp_before)
    return {
        "fmu": identifier, "mode": mode, "cycles": cycles, "warmup": warmup, "steps": steps,
        "rss_start_kib": samples[0] if samples else None, "rss_end_kib": rss_end,
        "growth_kib_per_cycle": slope(xs, samples) if measured > 1 else float("nan"),
        "growth_end_minus_start_kib_per_cycle":
            (rss_end - samples[0]) / (measured - 1) if measured > 1 else float("nan"),
        "fds_before": fds_before, "fds_after": open_fds(),
        "tmpdir": str(tmp), "temp_entries_left": left,
        "sys_path_added_per_cycle": (paths[-1] - paths[0]) / (measured - 1) if measured > 1 else 0.0,
        "objects_added_per_cycle": ((objects[-1][1] - objects[0][1]) / (objects[-1][0] - objects[0][0])
                                    if len(objects) > 1 else 0.0),
        "ms_per_cycle": 1e3 * elapsed / max(1, cycles - warmup),
    }


# --------------------------------------------------------------------------------------
# the parent: one child process per FMU and mode
# --------------------------------------------------------------------------------------
_NAMESPACE: list = []


def _needs_tmp() -> bool:
    """True when the child needs something under /tmp (a virtual environment or a clone
    there): a new /tmp mounted over it would hide the interpreter or the packages."""
    import galloping

    needed = [sys.executable, sys.prefix, sys.base_prefix, __file__, galloping.__file__,
              *os.environ.get("PYTHONPATH", "").split(os.pathsep)]
    tmp = os.path.realpath("/tmp")
    return any(p and (os.path.realpath(p) + os.sep).startswith(tmp + os.sep) for p in needed)


def private_tmp_supported() -> bool:
    """True when this process may run a child with its own /tmp (a mount namespace via
    ``unshare -m``, which needs root or user namespaces); checked once."""
    if not _NAMESPACE:
        ok = False
        if shutil.which("unshare") and sys.platform.startswith("linux") and not _needs_tmp():
            with tempfile.TemporaryDirectory(prefix="instance_cycles_probe_") as folder:
                try:
                    out = subprocess.run(["unshare", "-m", "--propagation", "private", "sh", "-c",
                                          'mount --bind "$0" /tmp && touch /tmp/probe', folder],
                                         capture_output=True, timeout=30)
                    ok = out.returncode == 0 and (Path(folder) / "probe").is_file()
                except (OSError, subprocess.SubprocessError):
                    ok = False
        _NAMESPACE.append(ok)
    return _NAMESPACE[0]


def measure(fmu_path, cycles=1000, warmup=50, steps=10, mode="instance",
            timeout=1800) -> dict:
    """Run :func:`run_cycles` in a fresh process whose temporary folder is a new, empty
    folder; the measurements, plus the child's return code and what it left there.

    Where the machine allows it (root: ``unshare -m``), the child runs in its own mount
    namespace with that folder mounted over /tmp, so that anything it writes to /tmp, by
    ``tempfile`` or by a hard-coded path, is seen (the machine is shared: the real /tmp
    has other people's files). Otherwise TMPDIR points to the folder (``tempfile`` only).
    """
    private = Path(tempfile.mkdtemp(prefix="instance_cycles_"))
    carried = private / "fmu"
    carried.mkdir()
    shutil.copy2(fmu_path, carried / Path(fmu_path).name)
    child = [sys.executable, str(Path(__file__).resolve()), "--child", "", "--cycles",
             str(cycles), "--warmup", str(warmup), "--steps", str(steps), "--mode", mode]
    env = dict(os.environ)
    if private_tmp_supported():
        env.pop("TMPDIR", None)
        child[3] = f"/tmp/fmu/{Path(fmu_path).name}"
        command = ["unshare", "-m", "--propagation", "private", "sh", "-c",
                   'mount --bind "$0" /tmp && exec "$@"', str(private), *child]
        isolation = "own /tmp (mount namespace)"
    else:
        env["TMPDIR"] = str(private)
        child[3] = str(carried / Path(fmu_path).name)
        command = child
        isolation = "TMPDIR"
    try:
        out = subprocess.run(command, capture_output=True, text=True, env=env, timeout=timeout)
        lines = [line for line in out.stdout.splitlines() if line.startswith("{")]
        result = json.loads(lines[-1]) if lines else {"fmu": Path(fmu_path).stem, "mode": mode}
        result["returncode"] = out.returncode
        result["stderr"] = out.stderr[-2000:]
        result["isolation"] = isolation
        result["temp_left_after_exit"] = sorted(set(os.listdir(private)) - {"fmu"})
    finally:
        shutil.rmtree(private, ignore_errors=True)
    return result


def _fmu_paths(names, fmu_dir):
    paths = []
    for name in names:
        if name.endswith(".fmu"):
            paths.append(Path(name))
            continue
        path = Path(fmu_dir) / f"{name}.fmu"
        if not path.is_file():
            from galloping_build import build_fmu   # the installed helper package

            path = build_fmu(name, fmu_dir)
        paths.append(path)
    return paths


def _table(results) -> str:
    head = (f"{'FMU':<14} {'mode':<9} {'cycles':>6} {'RSS start':>10} {'RSS end':>10} "
            f"{'KiB/cycle':>9} {'(end-start)':>11} {'fds':>7} {'temp left':>9} "
            f"{'sys.path/c':>10} {'objects/c':>9} {'ms/cycle':>8} {'rc':>4}")
    rows = [head, "-" * len(head)]
    for r in results:
        if "growth_kib_per_cycle" not in r:
            rows.append(f"{r['fmu']:<14} {r['mode']:<9} failed (rc {r['returncode']}): "
                        f"{r['stderr'][-300:]}")
            continue
        left = len(set(r["temp_entries_left"]) | set(r["temp_left_after_exit"]))
        rows.append(
            f"{r['fmu']:<14} {r['mode']:<9} {r['cycles']:>6} {r['rss_start_kib'] / 1024:>7.1f} MiB"
            f" {r['rss_end_kib'] / 1024:>6.1f} MiB {r['growth_kib_per_cycle']:>9.2f}"
            f" {r['growth_end_minus_start_kib_per_cycle']:>11.2f}"
            f" {r['fds_before']:>3}/{r['fds_after']:<3} {left:>9}"
            f" {r['sys_path_added_per_cycle']:>10.2f} {r['objects_added_per_cycle']:>9.1f}"
            f" {r['ms_per_cycle']:>8.1f} {r['returncode']:>4}")
    return "\n".join(rows)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cycles", type=int, default=1000)
    parser.add_argument("--warmup", type=int, default=50)
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument("--mode", default="instance", choices=(*MODES, "all"))
    parser.add_argument("--fmu", nargs="+", default=list(NAMES),
                        help="FMU names (built from the working tree) or .fmu paths")
    parser.add_argument("--fmu-dir", default=None, help="folder with the built FMUs")
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    parser.add_argument("--child", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:   # one FMU in this process
        print(json.dumps(run_cycles(args.child, args.cycles, args.warmup, args.steps, args.mode)),
              flush=True)
        return 0
    modes = MODES if args.mode == "all" else (args.mode,)
    with tempfile.TemporaryDirectory(prefix="instance_cycles_fmus_") as build_dir:
        paths = _fmu_paths(args.fmu, args.fmu_dir or build_dir)
        results = []
        for path in paths:
            for mode in modes:
                t0 = time.perf_counter()
                r = measure(path, args.cycles, args.warmup, args.steps, mode)
                r["wall_s"] = time.perf_counter() - t0
                results.append(r)
                if not args.json:
                    print(f"  {r['fmu']} ({mode}): done in {r['wall_s']:.0f} s", file=sys.stderr,
                          flush=True)
    if args.json:
        print(json.dumps(results, indent=1))
    else:
        print(_table(results))
        print(f"goal: below {GOAL_KIB_PER_CYCLE:g} KiB per cycle; 'KiB/cycle' is the "
              f"least-squares slope of VmRSS over the cycles after {args.warmup} warm-up "
              "cycles; 'fds' before/after; 'temp left': entries left in the run's own "
              "temporary folder (fmpy's extraction folders, anything the FMU made)")
        print("temporary folder of each run: " + ", ".join(sorted({r.get("isolation", "?") for r in results})))
        for r in results:
            left = sorted(set(r.get("temp_entries_left", [])) | set(r.get("temp_left_after_exit", [])))
            if left:
                print(f"left in the temporary folder by the {r['fmu']} ({r['mode']}) run: {left[:10]}")
    return 0 if all(r.get("returncode") == 0 for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
