"""Build the project's FMUs.

    python build_fmu.py                 # dist/GallopingLine.fmu (2 modes per direction)
    python build_fmu.py --modes 4       # dist/GallopingLine_4modes.fmu
    python build_fmu.py --out DIR

pythonfmu packs the slave script and the project folders; this script then completes
its modelDescription.xml (units with SI base exponents on every Real, minimum values,
InitialUnknowns, which pythonfmu 0.7.0 does not write) and adds the documentation, the
build configuration and the Python requirements.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

ROOT = Path(__file__).resolve().parent
FMU_SRC = ROOT / "fmu_src"
if str(FMU_SRC) not in sys.path:
    sys.path.insert(0, str(FMU_SRC))

from galloping import LineParameters, __version__  # noqa: E402
from galloping_fmi.documentation import line_documentation_html, nomenclature_markdown  # noqa: E402
from galloping_fmi.line import BUILD_CONFIG  # noqa: E402
from galloping_fmi.variables import DISPLAY_UNITS, UNITS, line_variables  # noqa: E402

REQUIREMENTS = "numpy>=1.24\nscipy>=1.10\nnumba>=0.59\n"


def default_fmu_name(modes: int) -> str:
    """GallopingLine.fmu for 2 modes, GallopingLine_<N>modes.fmu otherwise."""
    return "GallopingLine.fmu" if modes == 2 else f"GallopingLine_{modes}modes.fmu"


def complete_model_description(xml_bytes: bytes, variables) -> bytes:
    """Add units, minimum values, InitialUnknowns and the default experiment's
    description to pythonfmu's modelDescription.xml (FMI 2.0 element order kept)."""
    root = ET.fromstring(xml_bytes)
    by_name = {v.name: v for v in variables}
    used = sorted({v.unit for v in variables if v.unit})
    units = ET.Element("UnitDefinitions")
    for name in used:
        unit = ET.SubElement(units, "Unit", name=name)
        ET.SubElement(unit, "BaseUnit", {k: str(e) for k, e in UNITS[name].items()})
        if name in DISPLAY_UNITS:
            shown, factor = DISPLAY_UNITS[name]
            ET.SubElement(unit, "DisplayUnit", name=shown, factor=repr(factor))
    children = list(root)
    cosim = next(i for i, c in enumerate(children) if c.tag == "CoSimulation")
    root.insert(cosim + 1, units)
    outputs = []
    for index, sv in enumerate(root.find("ModelVariables"), start=1):
        v = by_name[sv.get("name")]
        typed = sv[0]
        if v.unit:
            typed.set("unit", v.unit)
        if v.minimum is not None:
            typed.set("min", repr(float(v.minimum)))
        if v.name == "n_quad":
            typed.set("min", "4")
        if v.causality == "output":
            outputs.append(index)
    structure = root.find("ModelStructure")
    for child in list(structure):
        if child.tag == "InitialUnknowns":
            structure.remove(child)
    initial = ET.SubElement(structure, "InitialUnknowns")
    for index in outputs:
        ET.SubElement(initial, "Unknown", index=str(index))
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def build_galloping_line(out_dir: Path | str = ROOT / "dist", modes: int = 2,
                         fmu_name: str | None = None) -> Path:
    """Build the GallopingLine FMU with ``modes`` modes per direction; return its path."""
    from pythonfmu.builder import FmuBuilder

    if int(modes) < 1:
        raise ValueError(f"modes = {modes}: must be >= 1")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / (fmu_name or default_fmu_name(modes))
    variables = line_variables(modes, LineParameters(n_modes=modes))
    with tempfile.TemporaryDirectory(prefix="galloping_build_") as tmp:
        tmp = Path(tmp)
        (tmp / BUILD_CONFIG).write_text(json.dumps({"n_modes": int(modes), "version": __version__}))
        (tmp / "requirements.txt").write_text(REQUIREMENTS)
        doc = tmp / "documentation"
        doc.mkdir()
        (doc / "index.html").write_text(line_documentation_html(variables, modes, __version__))
        built = FmuBuilder.build_FMU(
            FMU_SRC / "GallopingLine.py", dest=tmp / "GallopingLine.fmu",
            project_files=[FMU_SRC / "galloping", FMU_SRC / "galloping_fmi",
                           tmp / BUILD_CONFIG, tmp / "requirements.txt"],
            documentation_folder=doc,
            needsExecutionTool=False, canGetAndSetFMUstate=True, canSerializeFMUstate=True,
            canHandleVariableCommunicationStepSize=True)
        with zipfile.ZipFile(built) as src, zipfile.ZipFile(
                target, "w", compression=zipfile.ZIP_DEFLATED) as dst:
            for item in src.infolist():
                data = src.read(item.filename)
                if item.filename == "modelDescription.xml":
                    data = complete_model_description(data, variables)
                dst.writestr(item.filename, data)
    return target


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default=str(ROOT / "dist"), help="output folder (default dist/)")
    parser.add_argument("--modes", type=int, default=2, help="modes per direction N (default 2)")
    parser.add_argument("--print-nomenclature", action="store_true",
                        help="print the README's nomenclature table for these modes and stop")
    args = parser.parse_args(argv)
    if args.print_nomenclature:
        print(nomenclature_markdown(line_variables(args.modes, LineParameters(n_modes=args.modes))))
        return 0
    path = build_galloping_line(args.out, args.modes)
    print(f"built {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
