"""A wind source: the along-wind speed U(t) [m/s] at the conductor, as a function of time alone.

No FMI here; an FMU adapter wraps :class:`WindModel` and outputs ``U = speed(t)`` for the
line FMU's input ``U`` (which refuses negative values). Every quantity is SI.

The signal
----------
::

    U(t) = max(0, U_base(t) + U_g(t))

    U_base(t) = U_mean + u'(t)            (synthetic turbulence), or
              = interpolated record        (when ``series_file`` is given; U_mean and the
                                            turbulence are then not used)

* **Gust**: the deterministic discrete "1-cosine" gust (its shape as in the aircraft
  discrete-gust criterion, FAR / CS 25.341(a))::

      U_g(t) = A/2 (1 - cos(2 pi (t - t0)/T))   for t0 <= t <= t0 + T, else 0,

  ``A = gust_amplitude`` (a negative A is a lull), ``t0 = gust_start``,
  ``T = gust_duration``; peak A at t0 + T/2, zero value and zero slope at both ends.

* **Turbulence** u'(t): a sum of K = ``n_harmonics`` cosines (Shinozuka & Deodatis 1991,
  "Simulation of stochastic processes by spectral representation", Appl. Mech. Rev. 44)::

      u'(t) = sum_k a_k cos(2 pi (f_k t + p_k)),     a_k = c sqrt(2 S_u(f_k) df_k)

  - The band [f_min, f_max] is cut into K geometrically spaced bands
    ``e_j = f_min (f_max/f_min)^(j/K)``, j = 0..K (df_k = e_k - e_{k-1}); log spacing puts
    as many harmonics in each decade, where the energy of the spectrum lies (f S(f) is
    broad on a log axis).
  - The random numbers are SplitMix64's (Steele, Lea & Flood 2014, "Fast splittable
    pseudorandom number generators", OOPSLA; Vigna's reference splitmix64.c), written in
    the kernel (``galloping.kernel.wind``): ``u_i`` is the i-th (from 0) uniform double in
    [0, 1) of the generator started at ``seed``, a function of seed and i alone in 64-bit
    integer arithmetic. ``f_k = e_{k-1} + u_{k-1} df_k`` (one frequency drawn uniformly
    inside each band) and the phases in cycles ``p_k = u_{K+k-1}`` (``phases = 2 pi p_k``
    [rad]). The frequencies are therefore
    incommensurate: the signal is quasi-periodic and never repeats (no period; a sum with
    equally spaced f_k = k df would repeat every 1/df; here the band widths give
    1/df_k from ~3e5 s at f_min to ~130 s at f_max, and the random f_k remove even that).
    (Earlier versions drew them with numpy's ``default_rng(seed)`` (PCG64): the realisation
    of every seed changed once, when the generator moved into the kernel so that the
    native WindGust FMU draws the same numbers.)
  - S_u is the target spectrum (below). The constant c rescales the amplitudes so that
    ``sum_k a_k^2 / 2 = sigma_u^2`` **exactly**: the variance that the published spectrum
    puts outside [f_min, f_max] (and the small quadrature error of sampling S at one
    point per band) is redistributed in proportion inside the band, so the standard
    deviation of a long record equals ``sigma_u = turbulence_intensity * U_mean`` as
    specified, at the price of the resolved spectrum being ``c^2 S_u(f)`` with
    ``c^2 = 1/resolved_variance_fraction`` (for the band defaults and the Kaimal spectrum,
    L_u = 78 m: 0.921 at U_mean = 5 m/s, 0.927 at 10 m/s, i.e. c = 1.04).
    ``target_spectrum(f)`` returns this resolved spectrum; ``target_spectrum(f,
    resolved=False)`` the published one.
  - u'(t) depends on t alone (and on the parameters): the same seed gives the same wind
    for any communication step, any evaluation order and after any rollback. The set-up
    and the sum are the kernel's compiled functions, run by the native WindGust FMU
    compiled ahead of time and by the pythonfmu WindGust FMU through the kernel library
    it carries (compiled ahead of time, numba not imported), or through numba's JIT where
    it carries none: they give the same bits (tested). The sum runs over k = 1..K in this order, from 0.0:
    ``U = max(0, (U_mean + u'(t)) + U_g(t))``. The cosines are evaluated without libm
    (``cos_2pi``: exact reduction of f_k t + p_k to one cycle, then a polynomial; max
    error 2.5e-15 against numpy.cos), so the sum itself uses IEEE +, -, * only, and the
    random numbers are integer arithmetic; across machines the values can differ only
    through last-bit differences of libm's pow in the band edges and amplitudes (~1e-16
    relative, a phase error ~1e-16 f t) and of libm's cos in the gust. Not checked across
    machines.
  - Cost (K = 2000, the project's shared 2-core AMD EPYC VM): a scalar ``speed(t)`` 13-16 us
    (the compiled sum, 2000 polynomial cosines, and numba's call); in bulk 4.3 ns per
    harmonic and time (a 6 h record at 0.25 s, 86 400 times: 0.74 s). (The numpy sum
    that the kernel replaced cost 20-60 us per scalar and 14 ns per harmonic and time.)

* **Never below zero**: ``U = max(0, .)`` (and -0.0 is returned as +0.0). u'(t) is very
  nearly Gaussian (a sum of 2000 independent-phase terms), so without a gust the clip acts
  on a fraction Phi(-1/I) of the time, I = ``turbulence_intensity``: never for the default
  I = 0; 1.3e-11 for I = 0.15; 4.3e-4 for I = 0.3; 2.3 % for I = 0.5; 16 % for I = 1
  (measured, 6 h at 0.2 s, U_mean = 10 m/s, seed 1: 0; 4.6e-4; 2.3 %; 15.8 %). Where it
  acts it raises the mean and lowers the standard deviation of the clipped record (for
  I = 1: mean 1.08 U_mean, std 0.86 sigma_u, as for a clipped Gaussian). A recorded
  series is >= 0 by validation; only a negative gust amplitude (a lull) larger than the
  local speed triggers the clip there.

Target spectra (one-sided, [m^2/s^2/Hz], f in Hz; T = L_u/U_mean [s], Taylor's frozen
turbulence, L_u = ``length_scale``)
-------------------------------------------------------------------------------------------
* ``spectrum = 1``: **Kaimal**, in the form of IEC 61400-1:2005 (ed. 3), Annex B (Kaimal
  spectral model, Table B.1; after Kaimal et al. 1972, Q. J. R. Meteorol. Soc. 98)::

      S_u(f) = sigma_u^2 * 4 T / (1 + 6 f T)^(5/3)

* ``spectrum = 2``: **von Karman** (von Karman 1948; in this form ESDU 74031 / 85020 and
  Simiu & Scanlan, "Wind Effects on Structures", 3rd ed. 1996, s.2.3)::

      S_u(f) = sigma_u^2 * 4 T / (1 + 70.8 (f T)^2)^(5/6)

Both integrate to sigma_u^2 over 0 < f < inf (the von Karman one to 0.99986 sigma_u^2
with the published 70.8 in place of the exact (2 sqrt(pi) Gamma(1/3)/Gamma(5/6))^2 =
70.780) and have S_u(0) = 4 sigma_u^2 L_u/U_mean, so ``length_scale`` is the
integral length scale L_u = U_mean * (integral time scale) for both; both fall as
f^(-5/3) (inertial subrange) at high f.

Default length scale
--------------------
``length_scale = 78 m``: EN 1991-1-4:2005 Annex B, eq. (B.1),
``L(z) = L_t (z/z_t)^alpha`` with L_t = 300 m, z_t = 200 m, ``alpha = 0.67 + 0.05 ln z0``,
evaluated for a conductor at z = 15 m in open terrain (terrain category II,
z0 = 0.05 m, alpha = 0.520): L = 300 (15/200)^0.520 = 78.0 m. (The EN 50341-1 overhead-line
standard refers to EN 1991-1-4 for wind.) For comparison the IEC 61400-1 Kaimal scale
``8.1 * 0.7 z`` gives 85 m at 15 m. EN's L(z) is used here as the integral length scale
of the Kaimal/von Karman forms above (EN's own spectrum, eq. B.2, is not offered).

Resolved band (defaults f_min = 1/1200 Hz, f_max = 2 Hz)
--------------------------------------------------------
* f_min: U_mean and sigma_u are 10-minute statistics (EN 1991-1-4 s.4.2-4.4, IEC
  61400-1); fluctuations much slower than 10 min are changes of the mean wind, not
  turbulence. 1/1200 Hz (a period of two averaging periods) keeps the flat low-frequency
  plateau of S_u (which ends near f ~ U/(6 L_u) ~ 0.01-0.02 Hz) and loses only 2.5-5 % of
  the variance below it (U_mean = 10-5 m/s, L_u = 78 m).
* f_max: 2 Hz covers the translational modes of the default span (0.44-0.89 Hz for the
  Table 1 line) with more than twice the highest one (the torsional modes, 2.85 Hz and
  up, are driven by the motion rather than by buffeting; raise f_max to reach them); it is
  the Nyquist frequency of a 0.25 s communication step (finer steps are needed to pass
  the whole band to the line); the
  f^(-5/3) tail above 2 Hz holds only 3-5 % of the variance, and eddies that small are
  not coherent over a span anyway (a uniform wind over the span overstates them).
"""
from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass
from typing import Tuple

import numpy as np

from . import kernel_library as _library
from . import wind_rules
from .jit import load_constants, load_kernel
from .kernel_library_companions import BoundWind
from .parameters import ParameterError, Range, check_fields, check_rules

_kernel = load_constants()   # the kernel's constants, plain Python (numba is not imported)

#: Spectrum codes of WindParameters.spectrum (the kernel's).
KAIMAL = _kernel.KAIMAL
VON_KARMAN = _kernel.VON_KARMAN
SPECTRUM_NAMES = {KAIMAL: "Kaimal", VON_KARMAN: "von Karman"}

#: Upper bound of n_harmonics: the evaluation cost grows linearly with it.
MAX_HARMONICS = 100_000

#: Accepted column names of a series_file (case-insensitive, a trailing "[unit]" ignored).
TIME_COLUMNS = ("time", "t")
SPEED_COLUMNS = ("speed", "u")

_TWO_PI = 2.0 * math.pi

#: Least share of the spectrum's variance that [f_min, f_max] must hold: the harmonics are
#: scaled by 1/sqrt(share), which must not blow a vanishing band up to the full sigma_u
#: (the kernel's set-up decides; galloping.wind_rules words the refusal).
MIN_RESOLVED_FRACTION = _kernel.MIN_RESOLVED_FRACTION

#: Allowed ranges of WindParameters' numeric fields: the one source for validate() and the
#: FMU's min/max (f_max > f_min: galloping.wind_rules.PARAMETER_RULES).
WIND_RANGES = {
    "U_mean": Range(0.0, 150.0, meaning="mean wind speed [m/s]"),
    "gust_start": Range(-1e9, 1e9, meaning="start time of the 1-cosine gust [s]"),
    "gust_duration": Range(0.0, 1e9, exclusive_minimum=True, meaning="duration of the 1-cosine gust [s]"),
    "gust_amplitude": Range(-150.0, 150.0, meaning="peak of the 1-cosine gust [m/s], negative for a lull"),
    "turbulence_intensity": Range(0.0, 1.0, meaning="turbulence intensity sigma_u/U_mean [-]"),
    "length_scale": Range(0.0, 1e5, exclusive_minimum=True, meaning="integral length scale L_u [m]"),
    "spectrum": Range(KAIMAL, VON_KARMAN, integer=True, words="must be 1 or 2",
                      meaning="1 = Kaimal, 2 = von Karman"),
    "seed": Range(0, 2**31 - 1, integer=True, words="must be in [0, 2147483647]", meaning="seed of the random frequencies and phases"),
    "n_harmonics": Range(1, MAX_HARMONICS, integer=True,
                         meaning="number of harmonics of the turbulence"),
    "f_min": Range(0.0, 1e3, exclusive_minimum=True, meaning="lowest resolved frequency [Hz]"),
    "f_max": Range(0.0, 1e3, exclusive_minimum=True, meaning="highest resolved frequency [Hz]"),
}


@dataclass(frozen=True)
class WindParameters:
    """Everything that defines the wind signal (field names become FMU variable names).

    Attributes
    ----------
    U_mean : mean wind speed [m/s], >= 0
    gust_start : start time t0 of the 1-cosine gust [s]
    gust_duration : duration T of the gust [s], > 0
    gust_amplitude : peak A of the gust [m/s] (0: no gust; < 0: a lull)
    turbulence_intensity : I = sigma_u / U_mean [-], in [0, 1] (0: steady)
    length_scale : integral length scale L_u [m], > 0 (EN 1991-1-4 (B.1) at z = 15 m,
        open terrain: 78 m)
    spectrum : 1 = Kaimal (IEC 61400-1), 2 = von Karman (ESDU)
    seed : seed of the SplitMix64 random numbers of frequencies and phases, in [0, 2^31 - 1]
    n_harmonics : number K of harmonics, in [1, 100000]
    f_min, f_max : resolved frequency band [Hz], 0 < f_min < f_max
    series_file : CSV record (columns time/t [s] and speed/U [m/s]) replacing U_mean and
        the turbulence; "" for none
    """

    U_mean: float = 5.0
    gust_start: float = 100.0
    gust_duration: float = 20.0
    gust_amplitude: float = 0.0
    turbulence_intensity: float = 0.0
    length_scale: float = 78.0
    spectrum: int = KAIMAL
    seed: int = 1
    n_harmonics: int = 2000
    f_min: float = 1.0 / 1200.0
    f_max: float = 2.0
    series_file: str = ""

    @property
    def sigma_u(self) -> float:
        """Target standard deviation of the turbulence, I * U_mean [m/s]."""
        return self.turbulence_intensity * self.U_mean

    def validate(self) -> "WindParameters":
        """Check every field (and read series_file if given); raise ParameterError naming
        the first bad one. Returns self so that it can be chained."""
        check_fields(self, WIND_RANGES)
        check_rules(wind_rules.PARAMETER_RULES, {"f_min": self.f_min, "f_max": self.f_max})
        if not isinstance(self.series_file, (str, os.PathLike)):
            raise ParameterError("series_file", self.series_file,
                                 "must be a file path (str), or \"\" for none",
                                 "recorded wind speed series")
        if os.fspath(self.series_file) != "":
            read_series(self.series_file)
        return self


def read_series(path) -> Tuple[np.ndarray, np.ndarray]:
    """Read a recorded wind series: (time [s], speed [m/s]) as float arrays.

    A CSV file with a header row naming a time column (``time`` or ``t``) and a speed
    column (``speed`` or ``U``); names are case-insensitive, surrounding spaces and a
    trailing unit in brackets (``time [s]``) are ignored, other columns are ignored,
    blank lines are skipped. Needs >= 2 rows, finite values, strictly increasing time and
    speed >= 0; anything else raises ParameterError naming ``series_file``.
    """
    shown = os.fspath(path)

    def bad(rule: str) -> ParameterError:
        return ParameterError("series_file", shown, rule, "recorded wind speed series (CSV)")

    if not os.path.exists(shown):
        raise bad("file not found")
    if not os.path.isfile(shown):
        raise bad("is not a regular file")
    try:
        with open(shown, newline="", encoding="utf-8-sig") as handle:
            rows = [row for row in csv.reader(handle) if any(cell.strip() for cell in row)]
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise bad(f"cannot be read as a CSV text file ({type(exc).__name__}: {exc})") from None
    if not rows:
        raise bad("is empty: needs a header row naming the columns time and speed")
    names = [_column_name(cell) for cell in rows[0]]
    columns = []
    for wanted, label in ((TIME_COLUMNS, "time"), (SPEED_COLUMNS, "speed")):
        found = [i for i, name in enumerate(names) if name in wanted]
        if len(found) != 1:
            what = "no" if not found else "more than one"
            raise bad(f"header {rows[0]!r} has {what} {label} column "
                      f"(accepted names: {' or '.join(wanted)}, case-insensitive)")
        columns.append(found[0])
    data = rows[1:]
    if len(data) < 2:
        raise bad(f"needs at least 2 data rows, has {len(data)}")
    values = np.empty((len(data), 2))
    for r, row in enumerate(data):
        line = r + 2
        for c, (col, label) in enumerate(zip(columns, ("time", "speed"))):
            if col >= len(row):
                raise bad(f"line {line}: no {label} value (row {row!r})")
            try:
                values[r, c] = float(row[col])
            except ValueError:
                raise bad(f"line {line}: {label} value {row[col]!r} is not a number") from None
    time, speed = values[:, 0].copy(), values[:, 1].copy()
    for arr, label in ((time, "time"), (speed, "speed")):
        bad_rows = np.flatnonzero(~np.isfinite(arr))
        if bad_rows.size:
            r = bad_rows[0]
            raise bad(f"line {r + 2}: {label} value {float(arr[r])!r} is not finite")
    steps = np.flatnonzero(np.diff(time) <= 0.0)
    if steps.size:
        r = steps[0]
        raise bad(f"time must be strictly increasing: line {r + 3} has t = {float(time[r + 1])!r} "
                  f"after t = {float(time[r])!r}")
    negative = np.flatnonzero(speed < 0.0)
    if negative.size:
        r = negative[0]
        raise bad(f"speed must be >= 0 m/s: line {r + 2} has {float(speed[r])!r}")
    return time, speed


class WindModel:
    """The wind speed U(t) [m/s] of a validated :class:`WindParameters`.

    ``speed(t)`` is a pure function of t (see the module docstring); the object holds no
    time state, so an FMU may evaluate it at any time, in any order, after any rollback.
    The harmonics are set up and summed by the compiled kernel (``galloping.kernel.wind``),
    the same functions that the native WindGust FMU runs compiled ahead of time.

    ``kernel_library``: the path of a compiled kernel library to try (the WindGust FMU
    passes the one in its resources/; the search rule and ``GALLOPING_KERNEL_LIBRARY``
    are :mod:`galloping.kernel_library`'s). With one, the set-up and :meth:`speed` at a
    scalar time (the FMU's path) are its calls and numba is not imported; :meth:`speed`
    of an array of times, :meth:`gust` and :meth:`turbulence` (bulk evaluation for
    scenarios and analysis) run numba's JIT (``galloping.jit.load_kernel``), loaded at
    their first use (:attr:`kernel`); both give the same bits. ``kernel_note`` says which
    kernel runs and why (one line), ``kernel_refused`` whether a library was found but
    not used, ``kernel_backend`` is "library" or "jit".

    Attributes (read-only arrays; empty without synthetic turbulence)
    ----------
    params : the validated WindParameters
    sigma_u : I * U_mean [m/s]
    band_edges : the K + 1 geometric band edges [Hz] (computed in every case)
    frequencies : f_k [Hz]; phases : 2 pi p_k [rad]; amplitudes : a_k [m/s]
    resolved_variance_fraction : sum_k S_u(f_k) df_k / sigma_u^2, the share of the
        published spectrum's variance inside [f_min, f_max] (NaN without turbulence);
        the amplitudes are scaled by 1/sqrt of it
    """

    def __init__(self, params: WindParameters | None = None, kernel_library=None):
        self.params = (WindParameters() if params is None else params).validate()
        p = self.params
        self.sigma_u = float(p.sigma_u)
        self._series = None
        if os.fspath(p.series_file) != "":
            self._series = read_series(p.series_file)
        library, self.kernel_note, self.kernel_refused = _library.find(kernel_library)
        self.kernel_backend = "jit" if library is None else "library"
        self._K = None if library is not None else _library.jit_kernel(self.kernel_note)
        K = _kernel
        raw = np.array([float(getattr(p, name)) for name in K.WIND_RAW_NAMES])
        W = np.zeros(K.wind_size(int(p.n_harmonics)))
        synthesise = 0 if self._series is not None else 1
        if library is None:
            status = self._K.wind_setup_in(raw, synthesise, W)
            self._lib = None
        else:   # kernel.wind_setup_in, compiled ahead of time
            self._lib = BoundWind(library, W, raw, synthesise)
            status = self._lib.status
        self._W = W
        self.resolved_variance_fraction = float(W[K.W_FRACTION])
        if status == K.WIND_STATUS_BAND_TOO_NARROW:
            raise ParameterError(wind_rules.BAND_NAME, p.f_min, wind_rules.BAND_RULE.format(
                f_min=p.f_min, f_max=p.f_max, fraction=self.resolved_variance_fraction,
                U_mean=p.U_mean, length_scale=p.length_scale,
                min_fraction=MIN_RESOLVED_FRACTION), wind_rules.BAND_MEANING)
        self._scale2 = float(W[K.W_SCALE2])
        e, f, c, a = K.wind_offsets(int(p.n_harmonics))   # the blocks (kernel.wind_blocks)
        edges, frequencies, cycles, amplitudes = (W[e:f].copy(), W[f:c].copy(), W[c:a].copy(),
                                                  W[a:a + (c - f)].copy())
        self.band_edges = edges
        if int(W[K.W_ACTIVE]) > 0:
            self.frequencies, self._phase_cycles, self.amplitudes = frequencies, cycles, amplitudes
        else:
            self.frequencies = self._phase_cycles = self.amplitudes = np.empty(0)
        self.phases = _TWO_PI * self._phase_cycles
        for arr in (self.band_edges, self.frequencies, self.phases, self.amplitudes,
                    self._phase_cycles):
            arr.setflags(write=False)

    @property
    def kernel(self):
        """The numba kernel package (``galloping.jit.load_kernel``): the JIT's calls, and
        with the compiled library those it lacks (bulk evaluation), loaded (numba
        imported) at the first use."""
        if self._K is None:
            self._K = _library.jit_kernel(self.kernel_note)
        return self._K

    def warm_up(self) -> None:
        """Load the FMU's call (a scalar :meth:`speed`) from numba's cache (or compile it)
        now, so that the first step is not slow; with the compiled library there is
        nothing to load."""
        self.speed(0.0)

    # -- the signal -----------------------------------------------------------------
    def speed(self, t):
        """Wind speed U(t) [m/s] at time(s) t [s]: a float for a scalar t, else an array of
        t's shape. Raises ValueError for non-finite times.

        Every time goes through the same compiled function (``wind_speed_at``; with a
        recorded series ``clip_speed`` of the series plus ``wind_gust_at``), so speed(t) ==
        speed([t])[0] exactly and the value for one t never depends on the other t's of
        a call. A scalar t calls the compiled library when there is one (the FMU's
        path), an array numba's JIT (the same bits).
        """
        if isinstance(t, (float, int, np.floating, np.integer)) and not isinstance(t, bool):
            t = float(t)
            if not math.isfinite(t):
                raise ValueError(f"wind speed: time must be finite, got {t!r}")
            lib = self._lib
            if self._series is None:
                return lib.speed(t) if lib is not None else self._K.wind_speed_at(self._W, t)
            time, speed = self._series
            base = float(np.interp(t, time, speed))
            if lib is not None:
                return lib.series_speed(base, t)
            return self._K.clip_speed(base + self._K.wind_gust_at(self._W, t))
        K = self.kernel
        arr, flat = self._times(t)
        out = np.empty(flat.size)
        if self._series is None:
            K.wind_speed_many(self._W, flat, out)
        else:
            time, speed = self._series
            K.series_speed_many(self._W, np.interp(flat, time, speed), flat, out)
        return float(out[0]) if arr.ndim == 0 else out.reshape(arr.shape)

    __call__ = speed

    @staticmethod
    def _times(t):
        arr = np.asarray(t, dtype=float)
        flat = np.ascontiguousarray(arr.reshape(-1))
        if not np.isfinite(flat).all():
            raise ValueError(f"wind speed: times must be finite, got {t!r}")
        return arr, flat

    def _each(self, function, t):
        arr = np.asarray(t, dtype=float)
        flat = np.ascontiguousarray(arr.reshape(-1))
        out = np.empty(flat.size)
        function(self._W, flat, out)
        return float(out[0]) if arr.ndim == 0 else out.reshape(arr.shape)

    def gust(self, t):
        """The 1-cosine gust U_g(t) [m/s] alone: a float for a scalar t, else an array."""
        return self._each(self.kernel.wind_gust_many, t)

    def turbulence(self, t):
        """The turbulent fluctuation u'(t) [m/s] alone (zero without turbulence): a float for
        a scalar t, else an array of t's shape."""
        return self._each(self.kernel.wind_turbulence_many, t)

    # -- spectra --------------------------------------------------------------------
    def _published(self, f) -> np.ndarray:
        """The published spectrum S_u(f) [m^2/s^2/Hz] with sigma_u^2 (module docstring): the
        kernel's ``published_spectrum_many``, the formula its harmonics' amplitudes use
        (numba's JIT, loaded at the first use)."""
        p = self.params
        f = np.asarray(f, dtype=float)
        if self.sigma_u == 0.0:
            return np.zeros(f.shape)
        flat = np.ascontiguousarray(f.reshape(-1))
        out = np.empty(flat.size)
        self.kernel.published_spectrum_many(flat, self.sigma_u ** 2, p.length_scale / p.U_mean,
                                            int(p.spectrum) == KAIMAL, out)
        return out.reshape(f.shape)

    def target_spectrum(self, f, resolved: bool = True) -> np.ndarray:
        """One-sided target spectrum of u' [m^2/s^2/Hz] at frequencies f [Hz] (f >= 0).

        ``resolved=True`` (default): the spectrum the harmonics follow, c^2 S_u(f) inside
        [f_min, f_max] and 0 outside (integrates to sigma_u^2 up to quadrature error).
        ``resolved=False``: the published Kaimal / von Karman S_u(f) over all f.
        Zero everywhere without synthetic turbulence (I = 0, U_mean = 0 or a series_file).
        """
        f = np.asarray(f, dtype=float)
        if self._series is not None:
            return np.zeros(f.shape)
        S = self._published(f)
        if not resolved:
            return S
        p = self.params
        return np.where((f >= p.f_min) & (f <= p.f_max), S * self._scale2, 0.0)

    def __repr__(self) -> str:
        p = self.params
        kind = (f"series_file={p.series_file!r}" if self._series is not None else
                f"U_mean={p.U_mean}, sigma_u={self.sigma_u:.4g}, "
                f"{SPECTRUM_NAMES[int(p.spectrum)]}, L_u={p.length_scale}")
        return f"WindModel({kind}, gust {p.gust_amplitude} m/s at {p.gust_start} s)"


#: sin(2 pi w) = w P(w^2) for |w| <= 1/4 (the kernel's SIN_2PI_COEFFS, constant term first).
_SIN_2PI_COEFFS = _kernel.SIN_2PI_COEFFS


def _cos_2pi(x: np.ndarray) -> np.ndarray:
    """cos(2 pi x) elementwise, in place (x, a float array, is overwritten and returned):
    the kernel's libm-free ``cos_2pi`` (exact reduction to one cycle, then a polynomial;
    max error 1e-15 over all x; numpy.cos of 2 pi x loses ~|x| 1e-16 rad to the rounding
    of 2 pi x instead)."""
    flat = x.reshape(-1)
    load_kernel().cos_2pi_many(flat, flat)
    return x


def _column_name(cell: str) -> str:
    name = cell.strip()
    if name.endswith("]") and "[" in name:
        name = name[:name.rindex("[")]
    return name.strip().lower()


def _integer(name: str, value, meaning: str) -> None:
    if isinstance(value, bool):
        raise ParameterError(name, value, "must be an integer", meaning)
    try:
        ok = math.isfinite(float(value)) and float(value).is_integer()
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        raise ParameterError(name, value, "must be an integer", meaning)
