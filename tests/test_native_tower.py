"""TowerNative.fmu: the tower kernel compiled ahead of time with the C FMI core.

It must be the pythonfmu Tower FMU's twin (same variables and XML, the same numbers bit
for bit: default run, driven inputs with the prediction of the line's forces active, FMU
state rollback and serialisation), need nothing but the C library (ldd; a C host with a
clean environment), and refuse bad inputs, a state that is no longer finite and bad
parameters with the pythonfmu FMU's messages. And the kernel's step is the physics it
was: the exact solution of each oscillator (scipy's matrix exponential) and of the
predicted load (docs/MODEL.md s.10, s.10.1).
"""
import json
import math
import struct
import subprocess
import sys
import zipfile
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu
from scipy.linalg import expm

from exit_helpers import compile_c_host, parse_c_host_output, run_c_host_fmus, unzip_fmu
from galloping.jit import load_kernel
from galloping.parameters import ParameterError
from galloping.tower import TowerParameters
from galloping_cosim.slave import Slave

FMI2_DISCARD, FMI2_ERROR = 2, 3
OUTPUTS = ["u", "v", "w", "u_dot", "v_dot", "w_dot", "u_ddot", "v_ddot", "w_ddot", "u_ahead",
           "v_ahead", "w_ahead", "v_ddot_ahead", "w_ddot_ahead", "t_out"]
SIDE = ["K{s}_x", "u{s}_reported", "u{s}_far_reported", "t{s}_forces", "u{s}_far",
        "u{s}_far_dot", "t{s}_far"]
INPUTS = [f"F{s}_{a}" for s in "12" for a in "xyz"] + [f.format(s=s) for s in "12" for f in SIDE]
#: the Tower FMU's static forces (a tower between two default spans, LineParameters())
STATIC = TowerParameters.for_spans().static_forces


def _slave(path, name="tower"):
    md = read_model_description(str(path))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu, vr


def _driven_inputs(n, h, seed=11):
    """n rows of the 20 inputs as a span on each side and the far towers would report
    them (Jacobi: the values of the communication point): forces around the static ones,
    K = EA/L_e of a default span, displacements at which they were computed, their time,
    the far towers' motion and its time; every 7th row repeats the last sample's time on
    side 1 (a master that did not step the line)."""
    rng = np.random.default_rng(seed)
    rows, t = [], 0.0
    for k in range(n):
        w = 2.0 * math.pi * 0.9 * t
        forces = STATIC + np.array([400.0 * math.sin(w), 80.0 * math.cos(w), 30.0,
                                    -300.0 * math.sin(1.3 * w), -50.0, 20.0 * math.sin(w)])
        forces += rng.normal(0.0, 5.0, 6)
        side = []
        for s in (1, 2):
            t_forces = rows[-1][6 + 3] if (s == 1 and k % 7 == 6) else t
            side += [1.6e5, 1e-3 * math.sin(w + s), 2e-3 * math.cos(w - s), t_forces,
                     1e-3 * math.sin(w + 2 * s), 1e-2 * math.cos(w + s), t - (h if s == 2 else 0.0)]
        rows.append(np.concatenate([forces, side]))
        t += h
    return np.array(rows)


def _drive(path, rows, h):
    """Outputs after setting each row (before the step: the outputs' update) and after
    its step from t = k h (the master's times, as fmpy adds them)."""
    fmu, vr = _slave(path)
    ins, outs = [vr[n] for n in INPUTS], [vr[n] for n in OUTPUTS]
    before, after, t = [], [], 0.0
    for row in rows:
        fmu.setReal(ins, list(row))
        before.append(fmu.getReal(outs))
        fmu.doStep(t, h)
        t += h
        after.append(fmu.getReal(outs))
    fmu.terminate()
    fmu.freeInstance()
    return np.array(before), np.array(after)


# -- the binary ------------------------------------------------------------------------
def test_binary_needs_only_the_c_library(native_tower_fmu, tmp_path):
    library = unzip_fmu(native_tower_fmu, tmp_path) / "binaries" / "linux64" / "TowerNative.so"
    needed = subprocess.run(["ldd", str(library)], capture_output=True, text=True, check=True).stdout
    names = {line.split()[0] for line in needed.splitlines() if line.strip()}
    assert not any("python" in n for n in names), needed
    assert {n.split(".so")[0] for n in names} <= {"linux-vdso", "libm", "libc", "/lib64/ld-linux-x86-64"}, needed
    exported = subprocess.run(["nm", "-D", "--defined-only", str(library)], capture_output=True,
                              text=True, check=True).stdout
    symbols = [line.split()[-1] for line in exported.splitlines() if line.strip()]
    assert symbols and all(s.startswith("fmi2") for s in symbols), symbols


def test_fmpy_validate_and_fmutool_check_find_no_problem(native_tower_fmu):
    assert validate_fmu(str(native_tower_fmu)) == []
    out = subprocess.run(["fmutool", "-input", str(native_tower_fmu), "-check"],
                         capture_output=True, text=True, timeout=120)
    text = out.stdout + out.stderr
    assert out.returncode == 0, text
    assert "seems to be compliant with FMI-2.0" in text and "No semantic error" in text, text
    assert "ERROR" not in text.replace("logStatusError", ""), text


def test_model_description_is_the_pythonfmu_fmus_with_its_own_identity(tower_fmu, native_tower_fmu):
    def read(path):
        with zipfile.ZipFile(path) as z:
            return ET.fromstring(z.read("modelDescription.xml"))
    a, b = read(tower_fmu), read(native_tower_fmu)
    assert b.find("CoSimulation").get("modelIdentifier") == "TowerNative"
    assert a.get("guid") != b.get("guid")
    for tag in ("UnitDefinitions", "DefaultExperiment", "ModelVariables", "ModelStructure"):
        assert ET.tostring(a.find(tag)) == ET.tostring(b.find(tag)), tag


# -- the same numbers --------------------------------------------------------------------
def test_default_run_equals_the_pythonfmu_fmu(tower_fmu, native_tower_fmu):
    kwargs = dict(stop_time=20.0, output_interval=0.01)
    a, b = simulate_fmu(str(tower_fmu), **kwargs), simulate_fmu(str(native_tower_fmu), **kwargs)
    assert a.dtype.names == b.dtype.names and len(a) == len(b) == 2001
    for name in a.dtype.names:
        assert np.array_equal(a[name], b[name]), name
    assert np.all(a["u"] == 0.0) and a["t_out"][-1] == pytest.approx(20.0)   # at rest


def test_driven_inputs_with_the_prediction_equal_the_pythonfmu_fmu(tower_fmu, native_tower_fmu):
    h = 0.005
    rows = _driven_inputs(600, h)
    a_before, a_after = _drive(tower_fmu, rows, h)
    b_before, b_after = _drive(native_tower_fmu, rows, h)
    assert np.array_equal(a_after, b_after), np.max(np.abs(a_after - b_after))
    assert np.array_equal(a_before, b_before), np.max(np.abs(a_before - b_before))
    # it moved, and the prediction acted: the mean accelerations over the next step are
    # not the current ones, and the held forces (K = 0, no times) give another motion
    assert np.max(np.abs(a_after[:, 0])) > 1e-4 and np.max(np.abs(a_after[:, 1])) > 1e-6
    assert np.max(np.abs(a_after[:, 12] - a_after[:, 7])) > 1e-3 * np.max(np.abs(a_after[:, 7]))
    held = rows.copy()
    held[:, 6:] = 0.0
    _, plain = _drive(native_tower_fmu, held, h)
    assert np.max(np.abs(plain[:, 0] - a_after[:, 0])) > 1e-2 * np.max(np.abs(a_after[:, 0]))


def test_state_rollback_and_serialisation_rerun_bit_identical(tower_fmu, native_tower_fmu):
    h = 0.01
    rows = _driven_inputs(160, h, seed=5)

    def run(path):
        fmu, vr = _slave(path)
        ins, outs = [vr[n] for n in INPUTS], [vr[n] for n in OUTPUTS]

        def ahead(k0, t0):
            got = []
            for k in range(k0, k0 + 60):
                fmu.setReal(ins, list(rows[k]))
                fmu.doStep(t0 + (k - k0) * h, h)
                got.append(fmu.getReal(outs))
            return np.array(got)
        ahead(0, 0.0)
        t, ahead_again = 60 * h, []
        state = fmu.getFMUstate()
        blob = fmu.serializeFMUstate(state)
        first = ahead(60, t)
        fmu.setFMUstate(state)
        ahead_again.append(ahead(60, t))
        restored = fmu.deSerializeFMUstate(blob)
        fmu.setFMUstate(restored)
        ahead_again.append(ahead(60, t))
        fmu.freeFMUstate(state)
        fmu.freeFMUstate(restored)
        if path == native_tower_fmu:
            with pytest.raises(FMICallException) as err:   # a damaged state is refused
                fmu.deSerializeFMUstate(bytes(blob[:-3]))
            assert err.value.status == FMI2_ERROR
        fmu.terminate()
        fmu.freeInstance()
        return first, ahead_again

    (a, a_again), (b, b_again) = run(tower_fmu), run(native_tower_fmu)
    assert all(np.array_equal(a, x) for x in a_again)
    assert all(np.array_equal(b, x) for x in b_again)
    assert np.array_equal(a, b)
    assert np.max(np.abs(b[:, 0])) > 1e-4


# -- bad input, a state no longer finite, bad parameters: the same words --------------------
@pytest.mark.parametrize("name,value,expected", [
    ("F1_x", 2e9, "input F1_x = 2000000000.0: must be in [-1e+09, 1e+09] N"),
    ("F2_z", math.nan, "input F2_z = nan: must be finite"),
    ("K1_x", -1.0, "input K1_x = -1.0: must be in [0, 1e+12] (axial stiffness EA/L_e of the "
                   "span on side 1 [N/m])"),
    ("u2_far", math.inf, "input u2_far = inf: must be finite (longitudinal displacement of the "
                         "far support of side 2 [m])"),
    ("t1_forces", 2e12, "input t1_forces = 2000000000000.0: must be in [-1e+12, 1e+12] (time at "
                        "which F1_* were computed [s])"),
])
def test_bad_input_is_discarded_with_the_pythonfmu_message(tower_fmu, native_tower_fmu, name,
                                                           value, expected):
    pushed = {"F2_x": STATIC[3] + 500.0}
    for path in (tower_fmu, native_tower_fmu):
        with Slave(path, pushed) as s:
            s.run(10, 0.01, ["u"])
            before = s.get(*OUTPUTS[:6])
            s.set(**{name: value})
            assert np.array_equal(s.get(*OUTPUTS[:6]), before)   # outputs kept, finite
            with pytest.raises(FMICallException) as err:
                s.step(0.01)
            assert err.value.status == FMI2_DISCARD
            assert expected in str(err.value), (path.name, str(err.value))
            assert np.array_equal(s.get(*OUTPUTS[:6]), before)   # the state is kept
            s.set(**{name: STATIC[INPUTS.index(name)] if name.startswith("F") else 0.0})
            s.step(0.01)                     # it goes on once the input is good again
            assert np.all(np.isfinite(s.get(*OUTPUTS)))


def _poisoned(path, blob: bytes) -> bytes:
    """The serialised state with the tower state u = u_dot = 1e308 (its next step
    overflows): the pythonfmu FMU's JSON, the native FMU's binary layout (native_state.c:
    6 uint32, time, last time, the values, then the model state)."""
    if path.stem == "Tower":
        state = json.loads(blob.decode())
        state["model"][0] = state["model"][3] = 1e308
        return json.dumps(state).encode()
    n_values = struct.unpack_from("<6I", blob)[2]
    data = bytearray(blob)
    offset = 6 * 4 + 2 * 8 + 8 * n_values
    struct.pack_into("<d", data, offset, 1e308)
    struct.pack_into("<d", data, offset + 3 * 8, 1e308)
    return bytes(data)


def test_a_state_no_longer_finite_is_discarded_with_the_pythonfmu_message(tower_fmu, native_tower_fmu):
    expected = ("the tower state is no longer finite: the input forces are too large for the "
                "modal masses (largest |input| = 3e+04 N); the state is kept at the last good point")
    for path in (tower_fmu, native_tower_fmu):
        with Slave(path) as s:
            s.step(0.01)
            blob = s.fmu.serializeFMUstate(s.fmu.getFMUstate())
            s.fmu.setFMUstate(s.fmu.deSerializeFMUstate(_poisoned(path, bytes(blob))))
            with pytest.raises(FMICallException) as err:
                s.step(0.1)
            assert err.value.status == FMI2_DISCARD
            assert expected in str(err.value), (path.name, str(err.value))
            assert s.get("u", "u_dot").tolist() == [1e308, 1e308]


@pytest.mark.parametrize("name,value,expected", [
    ("mass_x", 0.0, "mass_x = 0.0: must be in [1, 1e+09] (longitudinal modal mass [kg])"),
    ("f_y", math.nan, "f_y = nan: must be finite (vertical natural frequency [Hz])"),
    ("xi_z", 1.0, "xi_z = 1.0: must be in [0, 1) (underdamped) (transverse damping ratio [-])"),
    ("line_stiffness_x", -1.0, "line_stiffness_x = -1.0: must be in [0, 1e+12] (stiffness of the "
                               "attached line ends [N/m])"),
    ("F2_y_static", 2e9, "F2_y_static = 2000000000.0: must be in [-1e+09, 1e+09] (static value "
                         "of input F2_y [N])"),
])
def test_bad_parameter_is_fmi2error_with_the_pythonfmu_message(native_tower_fmu, capsys, name,
                                                               value, expected):
    with pytest.raises(ParameterError) as err:   # the pythonfmu FMU's words
        TowerParameters(**{name: value}).validate()
    assert str(err.value) == expected
    md = read_model_description(str(native_tower_fmu))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(native_tower_fmu)),
                    modelIdentifier="TowerNative", instanceName="bad")
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu.instantiate(loggingOn=False)   # errors reach the logger even with logging off
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setReal([vr[name]], [value])
    with pytest.raises(FMICallException) as call:
        fmu.exitInitializationMode()
    assert call.value.status == FMI2_ERROR
    assert f"fmi2ExitInitializationMode: {expected}" in capsys.readouterr().out
    fmu.reset()                          # and starts over with good values
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.doStep(0.0, 0.01)
    fmu.terminate()
    fmu.freeInstance()


# -- no Python in the host ---------------------------------------------------------------
def test_c_host_with_a_clean_environment_two_instances(native_tower_fmu, tmp_path):
    host = compile_c_host(tmp_path)
    unzipped = unzip_fmu(native_tower_fmu, tmp_path)
    env = {"PATH": "/usr/bin:/bin"}    # no LD_PRELOAD, PYTHONHOME, PYTHONPATH, no venv
    gets = ["u", "v_dot", "u_ddot", "u_ahead", "v_ddot_ahead"]
    sets = {"F2_x": (STATIC[3] + 500.0, STATIC[3] - 300.0), "K2_x": (1.6e5, 0.0)}
    p = run_c_host_fmus(host, [(unzipped, sets, gets)], n_steps=300, step=0.01, env=env)
    assert p.returncode == 0, (p.returncode, p.stderr[-2000:])
    values, state_lines = parse_c_host_output(p.stdout)
    assert state_lines and all("bit-identical" in line for line in state_lines), p.stdout
    for i in (0, 1):   # fmpy's numbers, driven the same way (step k from k h to (k + 1) h)
        with Slave(native_tower_fmu, {n: v[i] for n, v in sets.items()}) as s:
            last = s.run(300, 0.01, gets)[-1]
        for name, value in zip(gets, last):
            assert values[(f"TowerNative_{i + 1}", name)] == value, name
    assert values[("TowerNative_1", "u")] != values[("TowerNative_2", "u")]


@pytest.mark.slow
def test_build_fmu_native_builds_the_tower_twin(tmp_path):
    from conftest import ROOT

    p = subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), "--native", "--fmu", "Tower",
                        "--out", str(tmp_path)], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "TowerNative.fmu").is_file() and "TowerNative.fmu" in p.stdout


# -- the kernel's physics, against independent computations -------------------------------
def _augmented_step(k, c, m, load, dt, u, v):
    """(u, u') after dt [s] of m u'' + c u' + k u = load (constant) from (u, v), by
    scipy's matrix exponential of the augmented system [[A, b], [0, 0]] dt."""
    E = expm(np.array([[0.0, 1.0, 0.0], [-k / m, -c / m, load / m], [0.0, 0.0, 0.0]]) * dt)
    return E[:2] @ np.array([u, v, 1.0])


@pytest.mark.parametrize("dt", [1e-4, 0.01, 0.37, 5.0])
@pytest.mark.parametrize("added", [0.0, 3.2e5])
def test_kernel_step_is_the_exact_oscillator(dt, added):
    """kernel.tower_next for the tower with line stiffnesses and an added stiffness along
    x: the load dF - K_line (u(t) - u_n) - added u(t) is the oscillator of stiffness
    k + K_line (+ added) under dF + K_line u_n (docs/MODEL.md s.10, s.10.1)."""
    K = load_kernel()
    p = TowerParameters(mass_x=1200.0, f_y=7.0, xi_z=0.3, line_stiffness_x=1.5e5,
                        line_stiffness_z=4e4)
    T = np.zeros(K.TW_SIZE)
    K.tower_setup(p.raw(), T)
    s = np.array([2e-3, -1e-4, 5e-3, 0.03, -0.002, -0.01])
    load = np.array([120.0, -300.0, 45.0])
    got = np.empty(6)
    K.tower_next(T, s, *load, dt, added, got)
    k, c, m, K_line = p.stiffness, p.damping, p.modal("mass"), p.modal("line_stiffness")
    for d in range(3):
        stiff = k[d] + K_line[d] + (added if d == 0 else 0.0)
        u, v = _augmented_step(stiff, c[d], m[d], load[d] + K_line[d] * s[d], dt, s[d], s[3 + d])
        scale_u = abs(s[d]) + abs(s[3 + d]) * dt + abs(load[d]) / stiff
        scale_v = abs(s[d]) * math.sqrt(stiff / m[d]) + abs(s[3 + d]) + abs(load[d]) / math.sqrt(stiff * m[d])
        assert abs(got[d] - u) <= 1e-12 * scale_u, (d, got[d], u)
        assert abs(got[3 + d] - v) <= 1e-12 * scale_v, (d, got[3 + d], v)


def test_kernel_fmu_step_with_the_prediction_is_the_exact_solution():
    """kernel.tower_step after two samples of the inputs (so with a rate Rdot): the step
    from t is the exact oscillator of stiffness k + K_1 + K_2 along x under the load
    predicted for t + h/2, written out here from docs/MODEL.md s.10.1, and the outputs at
    t + h are the state, its acceleration under the load predicted at t + h and u + u_dot h/2."""
    K = load_kernel()
    p = TowerParameters()
    T = np.zeros(K.TW_SIZE)
    K.tower_setup(p.raw(), T)
    s, hist, out = np.zeros(6), np.zeros(K.TW_HISTORY_SIZE), np.zeros(K.TW_N_OUTPUTS)
    hist[K.TW_H_T:K.TW_H_T + 2] = np.nan
    h, F0 = 0.01, p.static_forces
    samples = []
    for n in range(3):
        t = n * h
        F = F0 + np.array([100.0 + 50 * n, 20.0 * n, -5.0 * n, -80.0 - 30 * n, 10.0, 3.0 * n])
        # per side: K, u_reported, u_far_reported, t_forces, u_far, u_far_dot, t_far
        u = np.concatenate([F, [1.6e5, 1e-3 * n, -2e-3, t, 4e-4 * n, 0.02, t],
                            [2.0e5, -1e-3, 5e-4 * n, t, -3e-4, -0.01 * n, t]])
        samples.append(u)
        s_before = s.copy()
        assert K.tower_step(T, s, hist, u, t, h, out) == K.STATUS_OK
    # the third step (t = 2h) by hand: R_s from the last two samples (the first is not used
    # for a rate), the load at the step's middle
    u1, u2, t = samples[1], samples[2], 2 * h

    def R(u_vec, j):
        o = 6 + 7 * (j // 3)
        value = u_vec[j] - F0[j]
        if j % 3 == 0:
            value += u_vec[o] * (u_vec[o + 1] - u_vec[o + 2])
        return value

    def predicted(tq):
        load = np.zeros(3)
        for j in range(6):
            o = 6 + 7 * (j // 3)
            rate = (R(u2, j) - R(u1, j)) / (u2[o + 3] - u1[o + 3])
            value = R(u2, j) + rate * (tq - u2[o + 3])
            if j % 3 == 0:
                value += u2[o] * (u2[o + 4] + u2[o + 5] * (tq - u2[o + 6]))
            load[j % 3] += value
        return load
    K_sum = u2[6] + u2[13]
    load = predicted(t + 0.5 * h)
    k, c, m = p.stiffness, p.damping, p.modal("mass")
    for d in range(3):
        stiff = k[d] + (K_sum if d == 0 else 0.0)
        u_d, v_d = _augmented_step(stiff, c[d], m[d], load[d], h, s_before[d], s_before[3 + d])
        assert s[d] == pytest.approx(u_d, rel=1e-11, abs=1e-18)
        assert s[3 + d] == pytest.approx(v_d, rel=1e-11, abs=1e-16)
    at_end = predicted(t + h)
    at_end[0] -= K_sum * s[0]
    acc = (at_end - c * s[3:] - k * s[:3]) / m
    np.testing.assert_array_equal(out[:6], s)
    np.testing.assert_allclose(out[6:9], acc, rtol=1e-11)
    np.testing.assert_allclose(out[9:12], s[:3] + s[3:] * h / 2, rtol=1e-14)
    assert out[14] == t + h


def test_kernel_input_check_agrees_with_the_rules():
    """kernel.tower_input_ok (the hot path of both FMUs) refuses exactly what
    galloping.tower_rules.INPUT_RULES name (the messages of both FMUs)."""
    from galloping import tower_rules

    K = load_kernel()
    rng = np.random.default_rng(3)
    special = [0.0, -0.0, 1e9, -1e9, 1.0000001e9, 1e12, -1e12, 1e6, -1e6, 1.000001e6, 2e12,
               math.nan, math.inf, -math.inf, -1e-300]
    good = np.concatenate([STATIC, [1.6e5, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0] * 2])
    checked = refused = 0
    for i in range(len(good)):
        for value in special + list(rng.normal(0.0, 1e6, 5)):
            u = good.copy()
            u[i] = value
            ok = bool(K.tower_input_ok(u))
            message = tower_rules.input_violation(u)
            assert ok == (message is None), (INPUTS[i], value, message)
            if message is not None:
                assert message.startswith(f"input {INPUTS[i]} = ")
                refused += 1
            checked += 1
    assert refused > 100 and checked - refused > 100
