"""How the project's FMUs connect to each other: the line-tower connection rules, written
once for every user of them (the coupled systems and SSP packages of
``galloping_cosim.system``, the FMI 3.0 terminals of ``galloping_build.fmi3``).

Names are the FMUs' variable names (a contract: add, never rename); ``{end}`` is a line's
support (A at x = 0, B at x = l), ``{far}`` the span's other end, ``{s}`` a tower's side
(1: the span before it, 2: the span after it). docs/MODEL.md s.10.1 says why each is there.
"""
from __future__ import annotations

#: Tower outputs -> line inputs at the end they support (suffix "" for displacements): what
#: the line should hold over its next step (docs/MODEL.md s.10.1): the displacements half
#: a step ahead and the mean accelerations over the next step; the velocities as they are.
TOWER_TO_LINE = (("u_ahead", "u{end}"), ("v_ahead", "v{end}"), ("w_ahead", "w{end}"),
                 ("v_dot", "v{end}_dot"), ("w_dot", "w{end}_dot"),
                 ("v_ddot_ahead", "v{end}_ddot"), ("w_ddot_ahead", "w{end}_ddot"))
#: Tower outputs for the lines' support displacements in a master that extrapolates them
#: itself (SystemDescription.extrapolated_connections): held output -> plain output.
EXTRAPOLATED_SUPPORTS = {"u_ahead": "u", "v_ahead": "v", "w_ahead": "w"}
#: What a tower needs to predict the force of a span it carries (docs/MODEL.md s.10.1),
#: per side: (source, output, tower input) with source "line" (the span), or "far" (the
#: tower at the span's other end); {s} is the tower's side, {end}/{far} the span's ends.
PREDICTION = (("line", "K_x", "K{s}_x"), ("line", "u{end}_reported", "u{s}_reported"),
              ("line", "u{far}_reported", "u{s}_far_reported"), ("line", "t_out", "t{s}_forces"),
              ("far", "u", "u{s}_far"), ("far", "u_dot", "u{s}_far_dot"),
              ("far", "t_out", "t{s}_far"))
AXES = ("x", "y", "z")
#: Line output -> tower input of the conductor's force on the support, per axis.
FORCES = ("F{end}_{axis}", "F{s}_{axis}")
#: The tower side that carries a span's end: the tower at A has the span after it (side 2),
#: the tower at B the span before it (side 1).
SIDE_OF_END = {"A": "2", "B": "1"}
