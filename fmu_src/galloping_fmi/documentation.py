"""Documentation of the GallopingLine FMU, generated from the same variable table as
the XML (``variables.line_variables``): ``documentation/index.html`` inside the FMU and
the nomenclature table of the README."""
from __future__ import annotations

import html

from .variables import Variable

C_HOST_NOTE = """The binary is pythonfmu's export library: it is not linked against libpython and
runs the model in an embedded CPython 3.11 with numpy, scipy and numba (see
resources/requirements.txt). Inside a Python host (fmpy) it uses that interpreter. From a
C/C++ importer, start the host with, for example:

    LD_PRELOAD=$PREFIX/lib/libpython3.11.so.1.0 \\
    PYTHONHOME=$PREFIX \\
    PYTHONPATH=<site-packages holding numpy, scipy, numba> \\
    ./my_master GallopingLine.fmu

where $PREFIX is the Python installation (python3 -c "import sys; print(sys.base_prefix)")."""

STATUS_NOTE = """pythonfmu 0.7.0 cannot return fmi2Error. Invalid parameters are reported (status
error) when leaving initialisation and then fmi2Fatal is returned; a non-finite or
negative wind input, a non-finite support input, a non-positive step or a diverging state
make fmi2DoStep return fmi2Discard with a message, and the state stays at the last good
communication point. Parameters set after initialisation are ignored with a warning.
Messages reach the importer's logger when logging is on (fmpy: debug_logging=True)."""

AERO_NOTE = """The paper gives neither the conductor diameter, nor the ice eccentricity, nor its nine
aerodynamic fitting coefficients. The defaults are a calibrated set (shared/AERO-DEFAULTS.md of
the project): D = 26.82 mm (LGJ-400/35, whose area matches Table 1), e_r = 7.5 mm, R_c = D/2,
r_y1 = -6, r_y3 = 40, r_z1 = -3, r_M1 = -6 (all others 0), chosen by a search within physically
plausible bounds for the qualitative behaviour of the paper's Fig. 2. They are not measured
data. Replace them with the r_ parameters, or fit a measured table with
galloping.aero.load_coefficient_table (CSV with alpha or alpha_deg, C_y, C_z, C_M)."""

EQUATIONS = """Static catenary y0(x) under m g; effective length L_e = int (1 + y0_x^2)^(3/2) dx.
Fields v, w, theta = sum_k q_k sin(k pi x / l) (k = 1..N) plus the quasi-static support field.
Dynamic tension  tau = (EA/L_e) [ uB - uA + sum c_k q_vk + 1/2 sum kap_k (q_vk^2 + q_wk^2) ].
Per mode j (3x3 constant mass block with the eccentric coupling m e_r cos/sin theta0):
  (m l/2)(q_vj'' + e_r cos theta0 q_thj'') = -(H + tau) kap_j q_vj - tau c_j + Q_vj - D_vj
  (m l/2)(q_wj'' + e_r sin theta0 q_thj'') = -(H + tau) kap_j q_wj + Q_wj - D_wj
  (I l/2) q_thj'' + (m l/2) e_r (cos theta0 q_vj'' + sin theta0 q_wj'') = -GJ kap_j q_thj + Q_thj - D_thj
Quasi-steady aerodynamics at Gauss-Legendre points: V_y = v_t + R_c theta_t, V_z = U - w_t,
alpha = theta - atan2(V_y, V_z), C = r0 + r1 alpha + r2 alpha^2 + r3 alpha^3,
F_v = 1/2 rho_a U_r^2 D C_y, F_w = 1/2 rho_a U_r^2 D C_z, M = 1/2 rho_a U_r^2 D^2 C_M.
Modal viscous damping D = 2 xi omega (mass) q'. Support forces F_A = (H + tau)(1, y0_x + v_x, w_x) at x = 0,
F_B = (H + tau)(-1, -y0_x - v_x, -w_x) at x = l. Integration: classical RK4 with equal sub-steps
no longer than max_internal_step inside each communication step."""


def _fmt(v: Variable) -> str:
    if v.start is None:
        return ""
    return str(v.start) if v.kind == "Integer" else f"{v.start:.6g}"


def nomenclature_markdown(variables: list[Variable]) -> str:
    """The README's nomenclature table (name, causality, meaning, unit, default)."""
    rows = ["| name | causality | meaning | unit | default |", "|---|---|---|---|---|"]
    for v in variables:
        rows.append(f"| `{v.name}` | {v.causality} | {v.description} | {v.unit or '-'} | {_fmt(v)} |")
    return "\n".join(rows)


def line_documentation_html(variables: list[Variable], n_modes: int, version: str) -> str:
    """documentation/index.html of the GallopingLine FMU."""
    esc = html.escape
    rows = "\n".join(
        f"<tr><td><code>{esc(v.name)}</code></td><td>{v.causality}</td><td>{esc(v.unit or '-')}</td>"
        f"<td>{esc(_fmt(v))}</td><td>{esc(v.description)}</td></tr>" for v in variables)
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>GallopingLine FMU</title>
<style>body{{font-family:sans-serif;max-width:60em;margin:2em auto}}td,th{{border-bottom:1px solid #ccc;padding:2px 6px;text-align:left}}pre{{background:#f4f4f4;padding:1em;overflow-x:auto}}</style>
</head><body>
<h1>GallopingLine ({n_modes} mode{'s' if n_modes > 1 else ''} per direction), version {esc(version)}</h1>
<p>FMI 2.0 co-simulation FMU of one iced overhead-line span between level supports A (x = 0)
and B (x = l): coupled in-plane (v, +y up), out-of-plane (w, +z downwind) and torsional (theta)
motion with the longitudinal motion condensed into a uniform dynamic tension, geometric
nonlinearity and nonlinear quasi-steady aerodynamics. Wind speed and support motion in; modal
coordinates, span displacements, tensions and support forces out. <b>All angles are radians.</b>
Default parameters: Table 1 of the paper (H = 30 kN, l = 125.88 m, m = 2.379 kg/m, ...).</p>
<h2>Equations in brief</h2><pre>{esc(EQUATIONS)}</pre>
<h2>Default aerodynamic coefficients and eccentricity</h2><p>{esc(AERO_NOTE)}</p>
<h2>Errors and statuses</h2><p>{esc(STATUS_NOTE)}</p>
<h2>Using it from a C/C++ importer</h2><pre>{esc(C_HOST_NOTE)}</pre>
<h2>Variables</h2>
<table><tr><th>name</th><th>causality</th><th>unit</th><th>default</th><th>description</th></tr>
{rows}
</table>
</body></html>
"""
