"""Long runs: rollback at random points of a 6-hour line run, and determinism.

(a) GallopingLine for 6 h (21600 s) at a 0.1 s communication step with a wind speed
    that varies in time: at seeded random times the state is saved (fmi2GetFMUstate and
    fmi2SerializeFMUstate), the run goes ahead some steps, the state is restored (from the
    state, or from the serialised bytes through fmi2DeSerializeFMUstate) and the same
    steps are run again: every output must be bit-identical to the first pass. The
    serialised state keeps its structure (and so its size, up to the text of the numbers:
    the state is JSON) over the whole run.
(b) Determinism: the same inputs give bit-identical outputs in two separate Python
    processes (different hash seeds) and in two runs in one process, for each FMU alone
    (time-varying inputs) and for the three coupled (wind -> line <-> two towers, a
    Gauss-Seidel loop, no SSP). The worker program of (b) is ``tests/long_run_worker.py``
    (``python tests/long_run_worker.py LINE.fmu TOWER.fmu WIND.fmu`` prints one JSON line).
"""
from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from long_run_worker import Raw, hexes

pytestmark = pytest.mark.slow   # a 6-hour run (~12 s) and two worker processes (~7 s)

WORKER = Path(__file__).resolve().with_name("long_run_worker.py")

HOURS_6 = 21600.0
STEP = 0.1
N_STEPS = int(round(HOURS_6 / STEP))
SEED = 20240611
N_ROLLBACKS = 8
#: a JSON number as Python writes it (also nan/inf, which json.dumps allows)
NUMBER = re.compile(r"-?(?:\d+(?:\.\d+)?(?:[eE][-+]?\d+)?|Infinity)|NaN")
MAX_NUMBER_TEXT = len("-2.2250738585072014e-308")   # the longest repr of a float


def wind_speed(k: np.ndarray) -> np.ndarray:
    """U at the start of step k [m/s]: slow swings and a faster ripple, always > 0."""
    t = k * STEP
    return 5.5 + 1.5 * np.sin(2 * np.pi * t / 1800.0) + 0.8 * np.sin(2 * np.pi * t / 47.0 + 1.0)


def test_rollback_at_random_points_of_a_6_hour_run_is_bit_identical(line_fmu):
    rng = np.random.default_rng(SEED)
    saves = np.sort(rng.choice(np.arange(100, N_STEPS - 3000), size=N_ROLLBACKS, replace=False))
    ahead = rng.integers(200, 1000, size=N_ROLLBACKS)
    from_bytes = rng.random(N_ROLLBACKS) < 0.5   # restore from the bytes or the state
    # the state's size and structure at the saves and every hour
    probes = set(range(0, N_STEPS + 1, int(3600 / STEP)))
    U = wind_speed(np.arange(N_STEPS + 1)).tolist()
    s = Raw(line_fmu, "six_hours", {"U": U[0]})
    refU = s.refs("U")
    fmu = s.fmu
    sizes, shapes, checked = {}, set(), []
    t0 = time.perf_counter()

    def save(k):
        state = fmu.getFMUstate()
        blob = fmu.serializeFMUstate(state)
        sizes[k] = len(blob)
        # the document with every number replaced by '#': must never change
        shapes.add(NUMBER.sub("#", blob.decode()))
        return state, blob

    def run(k0, n):
        out = []
        for k in range(k0, k0 + n):
            fmu.setReal(refU, [U[k]])
            fmu.fmi2DoStep(fmu.component, k * STEP, STEP, 1)
            out.append(s.output_bytes())
        return out

    k, i = 0, 0
    while k < N_STEPS:
        if k in probes:
            fmu.freeFMUstate(save(k)[0])
        if i < N_ROLLBACKS and k >= saves[i]:   # (a window may pass a save point)
            state, blob = save(k)
            first = run(k, int(ahead[i]))
            if from_bytes[i]:
                restored = fmu.deSerializeFMUstate(blob)
                fmu.setFMUstate(restored)
                fmu.freeFMUstate(restored)
            else:
                fmu.setFMUstate(state)
            fmu.freeFMUstate(state)
            again = run(k, int(ahead[i]))
            same = [a == b for a, b in zip(first, again)]
            assert all(same), (f"rollback {i} at t = {k * STEP:.1f} s ("
                               f"{'bytes' if from_bytes[i] else 'state'}): first difference "
                               f"{same.index(False)} steps later: {hexes(first[same.index(False)])} "
                               f"!= {hexes(again[same.index(False)])}")
            checked.append((round(k * STEP, 1), int(ahead[i]), "bytes" if from_bytes[i] else "state"))
            k += int(ahead[i])
            i += 1
            continue
        fmu.setReal(refU, [U[k]])
        fmu.fmi2DoStep(fmu.component, k * STEP, STEP, 1)
        k += 1
    fmu.freeFMUstate(save(k)[0])   # at 6 h
    final = hexes(s.output_bytes())
    s.close()
    wall = time.perf_counter() - t0
    print(f"6 h at {STEP} s: {wall:.1f} s wall; rollbacks (t [s], steps, from): {checked}; "
          f"serialised sizes {min(sizes.values())}..{max(sizes.values())} bytes "
          f"({len(sizes)} probes); q_v1 at 6 h = {float.fromhex(final[0]):.6g} m")
    assert len(checked) == N_ROLLBACKS
    assert all(math.isfinite(float.fromhex(x)) for x in final)
    # the serialised state is the same JSON document over the whole run up to the text
    # of its numbers ('0.0' at rest, '-0.012345678901234567' later): its size is not
    # byte-constant, but it cannot grow beyond every number at its longest repr
    assert len(shapes) == 1, shapes
    skeleton = shapes.pop()
    longest = len(skeleton) + skeleton.count("#") * (MAX_NUMBER_TEXT - 1)
    assert max(sizes.values()) <= longest, (sizes, longest)


@pytest.fixture(scope="module")
def worker_results(line_fmu, tower_fmu, wind_fmu):
    """The determinism worker in two processes at once, with different hash seeds."""
    procs = [subprocess.Popen([sys.executable, str(WORKER), str(line_fmu), str(tower_fmu),
                               str(wind_fmu)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, env=dict(os.environ, PYTHONHASHSEED=str(seed)))
             for seed in (1, 2)]
    results = []
    for p in procs:
        out, err = p.communicate(timeout=600)
        assert p.returncode == 0, f"worker failed (return code {p.returncode}): {err[-3000:]}"
        results.append(json.loads(out.strip().splitlines()[-1]))
    return results


@pytest.mark.parametrize("scenario", ["GallopingLine", "Tower", "WindGust", "coupled"])
def test_outputs_are_bit_identical_across_processes_and_runs(worker_results, scenario):
    (a1, a2), (b1, b2) = worker_results[0][scenario], worker_results[1][scenario]
    assert a1["steps"] > 0
    assert a1["digest"] == a2["digest"], f"two runs in one process differ: {a1['last']} {a2['last']}"
    assert b1["digest"] == b2["digest"], f"two runs in one process differ: {b1['last']} {b2['last']}"
    assert a1["digest"] == b1["digest"], f"two processes differ: {a1['last']} {b1['last']}"
    # the outputs move (a constant signal would prove little)
    assert a1["distinct"] > a1["steps"] // 2, a1
