"""Count crashes at process exit with and without the exit guard.

Runs an FMU (by default the tiny ExitDemo FMU that ``tests/exit_helpers.py`` builds) in
fresh fmpy processes and in the C host of ``tests/c_host/fmu_host.c``, each ``runs`` times
with the guard on and ``runs`` times with ``GALLOPING_DISABLE_EXIT_GUARD=1``, and prints::

    fmpy processes: guard on: X/20 crashed, guard off: Y/20 crashed
    C-host runs: guard on: X/20 crashed, guard off: Y/20 crashed
    fmpy processes with 2 simulations: guard on: X/20 crashed, guard off: Y/20 crashed

A run counts as crashed when its return code is not 0 (the return codes seen are listed).
The third line shows pythonfmu's per-instance reference defect: a second instantiation
in the same process. Takes a few minutes with the defaults (numba starts in each process).

``--project`` runs the project's own FMUs instead: every process loads GallopingLine, Tower
and WindGust, two instances of each (fmpy ``FMU2Slave`` in a fresh Python, and the C host
with its FMU-state check), ``--runs`` fmpy processes and ``--c-runs`` C-host runs per
guard setting, and prints::

    fmpy processes, all FMUs x2: guard on: X/20 crashed, guard off: Y/20 crashed
    C-host runs, all FMUs x2: guard on: X/10 crashed, guard off: Y/10 crashed
    C-host runs, GallopingLine x2: guard on: X/10 crashed, guard off: Y/10 crashed

(the last one because the heap damage is seen far more often with the line alone than with
all three libraries loaded). It also checks that every run that printed its values printed the same ones (C and fmpy).

Usage: ``python benchmarks/exit_crash_check.py [--runs 20] [--light] [--fmu X.fmu --steps N --step H]``
or ``python benchmarks/exit_crash_check.py --project [--runs 20] [--c-runs 10] [--guard-on-only] [--no-fmpy]``
(an FMU given with ``--fmu`` has the guard only if its slave script calls it).
"""
from __future__ import annotations

import argparse
import tempfile
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _load_exit_helpers():
    """tests/exit_helpers.py (the C host and process harness the exit tests use), by path."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("exit_helpers", ROOT / "tests" / "exit_helpers.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


_helpers = _load_exit_helpers()
GUARD_ENV_VAR, build_exit_demo_fmu, compile_c_host, run_c_host, run_fmpy_process = (
    _helpers.GUARD_ENV_VAR, _helpers.build_exit_demo_fmu, _helpers.compile_c_host,
    _helpers.run_c_host, _helpers.run_fmpy_process)

#: --project: (FMU, values set per instance, outputs) of each of the project's FMUs
PROJECT_RUN = (("GallopingLine", {"U": (5.0, 8.0)}, ["q_v1", "tau", "FA_y"]),
               ("Tower", {"F1_y": (-1400.0, -1500.0)}, ["v", "v_ddot"]),
               ("WindGust", {"U_mean": (6.0, 9.0), "turbulence_intensity": (0.1, 0.15)}, ["U"]))


def _count(processes) -> tuple[int, Counter]:
    codes = Counter(p.returncode for p in processes)
    return sum(n for code, n in codes.items() if code != 0), codes


def run(runs: int = 20, fmu: str | Path | None = None, n_steps: int = 8, step: float = 0.125,
        with_numba: bool = True, show: bool = True) -> dict[str, dict[str, tuple[int, Counter]]]:
    """Run the FMU ``runs`` times per host and guard setting; return and print the counts.

    Parameters
    ----------
    runs : int
        Processes per host and guard setting.
    fmu : path-like, optional
        FMU to check; default: build ExitDemo.fmu in a temporary folder.
    with_numba : bool
        Build ExitDemo with its numba kernel and scipy (as the real FMU); False: numpy only.
    n_steps : int
        Communication steps per simulation.
    step : float
        Communication step size. [s]
    show : bool
        Print the three summary lines.

    Returns
    -------
    dict
        ``{case: {"guard on"|"guard off": (crashed, Counter of return codes)}}``.
    """
    with tempfile.TemporaryDirectory(prefix="exit_crash_check_") as tmp:
        tmp = Path(tmp)
        fmu = Path(fmu) if fmu else build_exit_demo_fmu(tmp, with_numba=with_numba)
        host = compile_c_host(tmp)
        stop = n_steps * step
        cases = {
            "fmpy processes": lambda env: run_fmpy_process(fmu, stop, step, extra_env=env),
            "C-host runs": lambda env: run_c_host(host, fmu, n_steps, step, tmp, extra_env=env),
            "fmpy processes with 2 simulations": lambda env: run_fmpy_process(fmu, stop, step, repeat=2,
                                                                              extra_env=env),
        }
        results: dict[str, dict[str, tuple[int, Counter]]] = {}
        for case, launch in cases.items():
            results[case] = {}
            for setting, env in (("guard on", None), ("guard off", {GUARD_ENV_VAR: "1"})):
                results[case][setting] = _count([launch(env) for _ in range(runs)])
            if show:
                (on, on_codes), (off, off_codes) = results[case]["guard on"], results[case]["guard off"]
                print(f"{case}: guard on: {on}/{runs} crashed, guard off: {off}/{runs} crashed"
                      f"   (return codes on {dict(on_codes)}, off {dict(off_codes)})", flush=True)
    return results


def run_project(runs: int = 20, c_runs: int = 10, n_steps: int = 20, step: float = 0.05,
                settings=("guard on", "guard off"), show: bool = True, fmpy: bool = True) -> dict:
    """The project's three FMUs, two instances each per process, in fmpy and the C host.

    Returns ``{case: {setting: (crashed, Counter of return codes)}}`` and, under
    ``"values"``, the outputs that took more than one value over all runs (empty: every
    run, C host and fmpy, printed the same values).
    """
    from galloping_build import build_fmu

    with tempfile.TemporaryDirectory(prefix="exit_crash_check_") as tmp:
        tmp = Path(tmp)
        fmus = [(build_fmu(name, tmp / "fmus"), sets, gets) for name, sets, gets in PROJECT_RUN]
        unzipped = [(_helpers.unzip_fmu(f, tmp), sets, gets) for f, sets, gets in fmus]
        host = compile_c_host(tmp)
        cases = {
            "fmpy processes, all FMUs x2": (runs, lambda env: _helpers.run_fmpy_fmus_process(
                fmus, n_steps, step, extra_env=env)),
            "C-host runs, all FMUs x2": (c_runs, lambda env: _helpers.run_c_host_fmus(
                host, unzipped, n_steps, step, extra_env=env)),
            "C-host runs, GallopingLine x2": (c_runs, lambda env: _helpers.run_c_host_fmus(
                host, unzipped[:1], n_steps, step, extra_env=env)),
        }
        if not fmpy:
            del cases["fmpy processes, all FMUs x2"]
        results: dict = {}
        seen: dict = {}
        envs = {"guard on": None, "guard off": {GUARD_ENV_VAR: "1"}}
        for case, (count, launch) in cases.items():
            results[case] = {}
            for setting in settings:
                processes = [launch(envs[setting]) for _ in range(count)]
                for p in processes:
                    for key, value in _helpers.parse_c_host_output(p.stdout)[0].items():
                        seen.setdefault(key, set()).add(value)
                results[case][setting] = _count(processes)
            if show:
                parts = [f"{setting}: {results[case][setting][0]}/{count} crashed" for setting in settings]
                codes = ", ".join(f"{setting} {dict(results[case][setting][1])}" for setting in settings)
                print(f"{case}: {', '.join(parts)}   (return codes {codes})", flush=True)
        differing = sorted(".".join(key) for key, values in seen.items() if len(values) > 1)
        results["values"] = differing
        if show:
            print(f"outputs printed: {len(seen)}; with more than one value over all runs: "
                  f"{', '.join(differing) or 'none (C host and fmpy agree)'}")
    return results


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=20, help="processes per host and guard setting")
    parser.add_argument("--fmu", default=None, help="FMU to check (default: the ExitDemo FMU)")
    parser.add_argument("--steps", type=int, default=8, help="communication steps")
    parser.add_argument("--step", type=float, default=0.125, help="communication step size [s]")
    parser.add_argument("--light", action="store_true", help="ExitDemo without numba and scipy")
    parser.add_argument("--project", action="store_true",
                        help="the project's three FMUs, two instances each per process (fmpy and the C host)")
    parser.add_argument("--c-runs", type=int, default=10, help="with --project: C-host runs per guard setting")
    parser.add_argument("--guard-on-only", action="store_true", help="with --project: skip the guard-off runs")
    parser.add_argument("--no-fmpy", action="store_true", help="with --project: only the C-host runs")
    args = parser.parse_args(argv)
    if args.project:
        settings = ("guard on",) if args.guard_on_only else ("guard on", "guard off")
        run_project(runs=args.runs, c_runs=args.c_runs, settings=settings, fmpy=not args.no_fmpy)
        return
    run(runs=args.runs, fmu=args.fmu, n_steps=args.steps, step=args.step, with_numba=not args.light)


if __name__ == "__main__":
    main()
