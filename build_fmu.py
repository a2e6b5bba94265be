"""Build the project's FMUs and SSP packages into dist/.

    python build_fmu.py                    # every FMU: GallopingLine, Tower, WindGust
    python build_fmu.py --fmu Tower        # one of them
    python build_fmu.py --modes 4          # dist/GallopingLine_4modes.fmu
    python build_fmu.py --ssp              # also dist/LineWithTowers.ssp (its line:
                                           # dist/GallopingLine_12modes.fmu, built too)
    python build_fmu.py --ssp --spans 3    # also dist/LineSection_3spans.ssp
    python build_fmu.py --native           # dist/GallopingLineNative.fmu, TowerNative.fmu,
                                           # WindGustNative.fmu (no Python in the host; needs a
                                           # C compiler at build time)
    python build_fmu.py --native --fmu WindGust   # dist/WindGustNative.fmu alone
    python build_fmu.py --native --modes 4 # dist/GallopingLineNative_4modes.fmu
    python build_fmu.py --native --ssp     # the native FMUs and dist/LineWithTowersNative.ssp
    python build_fmu.py --fmi3             # dist/GallopingLineNative_fmi3.fmu, TowerNative_fmi3.fmu,
                                           # WindGustNative_fmi3.fmu: the native FMUs as FMI 3.0
                                           # co-simulation FMUs (same table; needs a C compiler)
    python build_fmu.py --fmi3 --fmu Tower --modes 4   # one of them / a mode variant
    python build_fmu.py --fmi3 --ssp       # and dist/LineWithTowersNative_fmi3.ssp (its FMI 3.0
                                           # FMUs; ecos runs it, libcosim 0.0.6 cannot)
    python build_fmu.py --print-nomenclature [--fmu NAME]
    eval "$(python build_fmu.py --host-env)"   # a shell for C/C++ importers of the FMUs

A thin command line over ``galloping_build`` (the FMU registry, the pythonfmu and native
builds, the XML completion) and ``galloping_cosim.ssp`` (SSP writer); ``--host-env`` is
``galloping_cosim.host_env``.
"""
from __future__ import annotations

import argparse
import sys


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv == ["--host-env"]:  # before the build's imports: it needs only the standard library
        from galloping_cosim.host_env import main as print_host_env

        return print_host_env()
    import galloping_build
    from galloping_build import registry

    pythonfmus = registry.names("pythonfmu")
    twins = {e.twin_of: e for e in registry.REGISTRY.values() if e.kind == "native"}
    modal = registry.modal_names()
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default=None, help="output folder (default dist/)")
    parser.add_argument("--fmu", choices=sorted(pythonfmus), help="build only this FMU")
    parser.add_argument("--modes", type=int, default=None,
                        help=f"{modal} with N modes per direction (default 2)")
    parser.add_argument("--ssp", action="store_true",
                        help="also write the SSP package of the coupled system (its line: the "
                             "variant that resolves the support reactions in the towers' band, "
                             "12 modes for the defaults, built too; docs/MODEL.md s.7.3)")
    parser.add_argument("--spans", type=int, default=None,
                        help="with --ssp: LineSection_<N>spans.ssp (N spans, N + 1 towers; with "
                             "--native LineSectionNative_<N>spans.ssp)")
    native_files = ", ".join(e.file_name() for e in twins.values())
    parser.add_argument("--native", action="store_true",
                        help=f"build {native_files} instead: the kernel compiled ahead of time "
                             "with a C FMI layer, runs without Python (needs a C compiler now)")
    parser.add_argument("--fmi3", action="store_true",
                        help="build the native FMUs as FMI 3.0 co-simulation FMUs "
                             "(<name>Native_fmi3.fmu; implies --native; docs/fmi3.md)")
    parser.add_argument("--print-nomenclature", action="store_true",
                        help="print the README's nomenclature table(s) and stop")
    parser.add_argument("--host-env", action="store_true",
                        help="print the 'export NAME=VALUE' lines (LD_PRELOAD, PYTHONHOME, PYTHONPATH) "
                             "that a C/C++ importer of the FMUs needs with this Python, and stop")
    args = parser.parse_args(argv)
    if args.host_env:
        parser.error("--host-env takes no other option")
    if args.spans is not None and not args.ssp:
        parser.error("--spans needs --ssp")
    if args.modes is not None and args.fmu is not None and not registry.REGISTRY[args.fmu].has_modes:
        parser.error(f"--modes applies to {modal} only")
    if args.native or args.fmi3:
        option = "--fmi3" if args.fmi3 else "--native"
        if args.print_nomenclature or (args.fmu is not None and args.fmu not in twins):
            parser.error(f"{option} builds {', '.join(e.name for e in twins.values())} "
                         "(with --modes, --out, --ssp) only")
        try:
            for name in [args.fmu] if args.fmu else list(twins):
                path = galloping_build.build_native_fmu(name, args.out,
                                                        registry.modes_of(name, args.modes),
                                                        fmi_version=3 if args.fmi3 else 2)
                print(f"built {path}")
            if args.ssp:
                from galloping_cosim import ssp

                path = ssp.write_ssp(args.out, spans=args.spans, native=True,
                                     fmi_version=3 if args.fmi3 else 2)
                print(f"built {path}")
        except (galloping_build.NativeBuildError, ValueError) as err:
            print(f"build_fmu.py: error: {err}", file=sys.stderr)
            return 2
        return 0
    if args.fmu:
        names = [args.fmu]
    else:
        names = [n for n in pythonfmus if args.modes is None or registry.REGISTRY[n].has_modes]
    if args.print_nomenclature:
        for name in names:
            if len(names) > 1:
                print(f"\n### {name}\n")
            print(galloping_build.nomenclature(name, registry.modes_of(name, args.modes)))
        return 0
    try:
        for name in names:
            path = galloping_build.build_fmu(name, args.out, registry.modes_of(name, args.modes))
            print(f"built {path}")
        if args.ssp:
            from galloping_cosim import ssp

            path = ssp.write_ssp(args.out, spans=args.spans)
            print(f"built {path}")
    except ValueError as err:
        print(f"build_fmu.py: error: {err}", file=sys.stderr)
        return 2
    return 0

if __name__ == "__main__":
    sys.exit(main())
