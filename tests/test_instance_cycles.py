"""Many instantiate/initialise/step/terminate/free cycles of each FMU in one process:
bounded memory growth, no file descriptor or temporary folder left behind, clean exit.

A short version of ``benchmarks/instance_cycles.py`` (which prints the real figures over
1000 cycles; the goal there is below 4 KiB per cycle): 200 cycles after 50 warm-up cycles,
each in a fresh process with its own empty temporary folder (its own /tmp where the
machine allows a mount namespace, else TMPDIR). The memory bound is generous (16 KiB
per cycle) because the machine is shared and RSS is noisy.
"""
import importlib.util
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow   # 250 instance cycles per FMU, each FMU in a fresh process (~17 s)

ROOT = Path(__file__).resolve().parent.parent
BOUND_KIB_PER_CYCLE = 16.0


def _benchmark():
    spec = importlib.util.spec_from_file_location("instance_cycles",
                                                  ROOT / "benchmarks" / "instance_cycles.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _check(r, bound=BOUND_KIB_PER_CYCLE):
    assert r["returncode"] == 0, f"the process failed (return code {r['returncode']}): {r['stderr']}"
    assert r["fds_after"] == r["fds_before"], f"file descriptors leaked: {r}"
    left = sorted(set(r["temp_entries_left"]) | set(r["temp_left_after_exit"]))
    assert left == [], f"left in the temporary folder ({r['isolation']}): {left}"
    assert r["growth_kib_per_cycle"] < bound, (
        f"{r['fmu']} ({r['mode']}): {r['growth_kib_per_cycle']:.1f} KiB per cycle "
        f"(RSS {r['rss_start_kib']} -> {r['rss_end_kib']} KiB over {r['cycles'] - r['warmup']} cycles)")


def test_instance_cycles_have_bounded_growth_and_leak_nothing(every_fmu):
    """The library loaded once, 250 instances created and freed (a master's pattern)."""
    r = _benchmark().measure(every_fmu, cycles=250, warmup=50, steps=10, mode="instance",
                             timeout=600)
    assert r["returncode"] == 0, r
    print(f"{r['fmu']}: {r['growth_kib_per_cycle']:.2f} KiB/cycle, fds {r['fds_before']}/"
          f"{r['fds_after']}, {r['ms_per_cycle']:.1f} ms/cycle, {r['isolation']}")
    _check(r)


@pytest.mark.parametrize("mode", ["library", "extract"])
def test_cycles_that_reload_or_reextract_leave_nothing(line_fmu, mode):
    """fmpy's own pattern (a new FMU2Slave per cycle; and a new extraction folder per
    cycle, as simulate_fmu does): no descriptor or folder left, clean exit. Each cycle
    there loads the library again (pythonfmu's cannot be unloaded), so the memory bound
    is not asserted; the benchmark prints it."""
    r = _benchmark().measure(line_fmu, cycles=40, warmup=10, steps=5, mode=mode, timeout=600)
    assert r["returncode"] == 0, r
    print(f"{r['fmu']} ({mode}): {r['growth_kib_per_cycle']:.2f} KiB/cycle")
    _check(r, bound=float("inf"))
