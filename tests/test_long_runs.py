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
    Gauss-Seidel loop written here, no SSP). This file is also the worker of (b):
    ``python tests/test_long_runs.py LINE.fmu TOWER.fmu WIND.fmu`` prints one JSON line.
"""
from __future__ import annotations

import ctypes
import hashlib
import json
import math
import os
import re
import shutil
import struct
import subprocess
import sys
import time


class Raw:
    """One FMU instance through fmpy's FMU2Slave (statuses above warning raise)."""

    def __init__(self, fmu_path, instance_name="long", start=None):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        self.md = read_model_description(str(fmu_path))
        self.unzipdir = extract(str(fmu_path))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.outputs = [v.valueReference for v in self.md.modelVariables if v.causality == "output"]
        self.output_names = [v.name for v in self.md.modelVariables if v.causality == "output"]
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzipdir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=instance_name)
        self.fmu.instantiate(loggingOn=False)
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.set(**(start or {}))
        self.fmu.exitInitializationMode()
        self._out = (ctypes.c_uint * len(self.outputs))(*self.outputs)
        self._values = (ctypes.c_double * len(self.outputs))()

    def set(self, **values):
        for name, value in values.items():
            v = self.vars[name]
            if v.type == "Real":
                self.fmu.setReal([v.valueReference], [float(value)])
            elif v.type in ("Integer", "Enumeration"):
                self.fmu.setInteger([v.valueReference], [int(value)])
            elif v.type == "Boolean":
                self.fmu.setBoolean([v.valueReference], [bool(value)])
            else:
                self.fmu.setString([v.valueReference], [str(value)])

    def refs(self, *names):
        return [self.vars[n].valueReference for n in names]

    def step(self, t, h):
        self.fmu.fmi2DoStep(self.fmu.component, t, h, 1)

    def output_bytes(self) -> bytes:
        """Every output, as the raw bytes of the doubles (bit-exact)."""
        self.fmu.fmi2GetReal(self.fmu.component, self._out, len(self.outputs), self._values)
        return bytes(self._values)

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self.unzipdir, ignore_errors=True)


# ======================================================================================
# (b) the determinism worker
# ======================================================================================
DT = 0.01
N_ALONE = 2000          # 20 s of each FMU alone
COUPLED_DT, N_COUPLED = 0.005, 1000   # 5 s of the coupled system


def _digest(chunks) -> str:
    return hashlib.sha256(b"".join(chunks)).hexdigest()


def _hexes(raw: bytes) -> list:
    return [float(x).hex() for x in struct.unpack(f"{len(raw) // 8}d", raw)]


def run_line(fmu):
    """The line under a wind speed and a support motion that vary in time."""
    s = Raw(fmu, "line", {"U": 5.0})
    U, vB = s.refs("U")[0], s.refs("vB")[0]
    chunks = []
    for k in range(N_ALONE):
        t = k * DT
        s.fmu.setReal([U, vB], [5.0 + 2.0 * math.sin(0.3 * t) + 0.5 * math.sin(2.1 * t),
                                0.02 * math.sin(1.7 * t)])
        s.step(t, DT)
        chunks.append(s.output_bytes())
    s.close()
    return chunks


def run_tower(fmu):
    """A tower under line forces that vary in time."""
    s = Raw(fmu, "tower")
    static = {n: s.vars[n].start for n in ("F2_x", "F2_y", "F1_z")}
    refs = s.refs("F2_x", "F2_y", "F1_z")
    chunks = []
    for k in range(N_ALONE):
        t = k * DT
        s.fmu.setReal(refs, [float(static["F2_x"]) + 500.0 * math.sin(0.7 * t),
                             float(static["F2_y"]) - 800.0 * math.sin(1.3 * t),
                             float(static["F1_z"]) + 300.0 * math.sin(2.9 * t)])
        s.step(t, DT)
        chunks.append(s.output_bytes())
    s.close()
    return chunks


def run_wind(fmu):
    """Turbulent wind with a gust (no inputs: a function of time)."""
    s = Raw(fmu, "wind", {"U_mean": 8.0, "turbulence_intensity": 0.15, "gust_amplitude": 3.0,
                          "gust_start": 5.0, "gust_duration": 4.0, "seed": 7})
    chunks = []
    for k in range(N_ALONE):
        s.step(k * DT, DT)
        chunks.append(s.output_bytes())
    s.close()
    return chunks


def coupled_system():
    """The project's description of one span between two towers, turbulent wind.

    Made before any FMU is instantiated: an FMU's slave script imports
    ``galloping_fmi.pythonfmu_workarounds.exit_guard`` under its plain name, so afterwards
    ``galloping_fmi`` in this process is the FMU's carried copy (in an extraction folder
    that fmpy may have deleted) and ``galloping_build`` can no longer import
    ``galloping_fmi.line`` (reported as a product bug)."""
    from galloping_cosim.ssp import system_description

    return system_description(wind_parameters={"U_mean": 8.0, "turbulence_intensity": 0.1})


def run_coupled(line, tower, wind, system):
    """wind -> line <-> towers A and B (the system description's parameters and
    connections), Gauss-Seidel in the order wind, line, towers."""
    paths = {"GallopingLine": line, "Tower": tower, "WindGust": wind}
    inst = {name: Raw(paths[model], name, system.parameters.get(name))
            for name, model in system.components.items()}
    links = {}   # destination instance -> ([source instance, source vr], [destination vr])
    for text in system.connections:
        src, dst = (part.strip() for part in text.split("->"))
        (s, sv), (d, dv) = src.split("."), dst.split(".")
        links.setdefault(d, []).append((s, inst[s].vars[sv].valueReference,
                                        inst[d].vars[dv].valueReference))
    order = ["wind", "line", "towerA", "towerB"]
    chunks = []
    for k in range(N_COUPLED):
        t = k * COUPLED_DT
        for name in order:
            for s, svr, dvr in links.get(name, ()):
                inst[name].fmu.setReal([dvr], inst[s].fmu.getReal([svr]))
            inst[name].step(t, COUPLED_DT)
        chunks.extend(inst[name].output_bytes() for name in order)
    for s in inst.values():
        s.close()
    return chunks


def determinism_worker(line, tower, wind) -> dict:
    """Each scenario twice in this process: digests of every output at every step."""
    system = coupled_system()
    scenarios = {"GallopingLine": lambda: run_line(line), "Tower": lambda: run_tower(tower),
                 "WindGust": lambda: run_wind(wind),
                 "coupled": lambda: run_coupled(line, tower, wind, system)}
    result = {}
    for name, run in scenarios.items():
        runs = []
        for _ in range(2):
            chunks = run()
            runs.append({"digest": _digest(chunks), "steps": len(chunks),
                         "distinct": len(set(chunks)), "last": _hexes(chunks[-1])})
        result[name] = runs
    return result


# ======================================================================================
# the tests
# ======================================================================================
if __name__ != "__main__":
    import numpy as np
    import pytest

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
                                   f"{same.index(False)} steps later: {_hexes(first[same.index(False)])} "
                                   f"!= {_hexes(again[same.index(False)])}")
                checked.append((round(k * STEP, 1), int(ahead[i]), "bytes" if from_bytes[i] else "state"))
                k += int(ahead[i])
                i += 1
                continue
            fmu.setReal(refU, [U[k]])
            fmu.fmi2DoStep(fmu.component, k * STEP, STEP, 1)
            k += 1
        fmu.freeFMUstate(save(k)[0])   # at 6 h
        final = _hexes(s.output_bytes())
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
        procs = [subprocess.Popen([sys.executable, __file__, str(line_fmu), str(tower_fmu),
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


if __name__ == "__main__":
    print(json.dumps(determinism_worker(*sys.argv[1:4])), flush=True)
