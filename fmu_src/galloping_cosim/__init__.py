"""galloping_cosim: what scenarios, tests, benchmarks and users share on top of the FMUs.

A step-by-step fmpy slave (``slave``), the coupling master (``master``), the SSP writer
(``ssp``) and the study executor (``study``); building and build-if-needed are
``galloping_build``'s (``build`` here: a deprecated shim over it). Dependencies run one way:
scenarios and benchmarks -> galloping_cosim -> galloping_build -> galloping_native ->
galloping_fmi (FMI adapters) -> galloping (physics).
"""
