"""Writes dist/RotaryInvertedPendulumLoop.ssp: the closed loop as an SSP 1.0 package
(with --tracking, dist/RotaryInvertedPendulumTracking.ssp: the three-FMU loop in which
ArmReference drives the controller's theta1_ref, a square wave of +-30 deg).

    python -m rip.ssp [--plant FMU] [--controller FMU] [--tracking [--reference FMU]] [--out SSP]

Everything but the parameter values is read from the two FMUs' modelDescription.xml:
connectors with their types and units, the unit definitions, the enumeration of the
controller's design method and the default experiment. The parameter set holds the
paper's scenario (rip.paper.ssp_parameters): Table 2, x0 = [0, 0.1, 0, 0] and the
discrete LQR with Q3, each value typed and unit-checked against the FMU.

The parameter set is bound per component (one .ssv per FMU, names relative to the
component, every set named PaperDefaults), not once at the system level: Ecos and
OSP libcosim read only a Component's ParameterBindings and silently ignore a
system-level one. Neither can read an ssv:Enumeration (Ecos refuses the SSP,
libcosim aborts the process) and libcosim ignores Enumeration variables altogether,
so an Enumeration parameter equal to the FMU's start value is left out (it changes
nothing); one that differs is written as ssv:Enumeration, which is valid SSP 1.0 and
loads in fmpy, but not in Ecos or libcosim.

Running it with fmpy: simulate_ssp does not read DefaultExperiment or the SSD's
ParameterBindings, so pass them:

    simulate_ssp(ssp, stop_time=10, step_size=1e-3, parameter_set=fmpy_parameter_set(ssp))
"""

import argparse
import io
import zipfile
from pathlib import Path

from lxml import etree

from . import paper
from .master import CONNECTIONS, CONTROLLER_FMU, DIST, PLANT_FMU, REFERENCE_CONNECTIONS, REFERENCE_FMU, ROOT, load

SSP = DIST / "RotaryInvertedPendulumLoop.ssp"
# The tracking loop: ArmReference's theta1_ref drives the controller's set-point.
TRACKING_SSP = DIST / "RotaryInvertedPendulumTracking.ssp"
# Its reference: a square wave of +-30 deg, period 8 s, from t = 1 s (the FMU's defaults, written out).
TRACKING_REFERENCE = {"profile": "square", "amplitude": 0.5235987755982988, "period": 8.0, "offset": 0.0,
                      "start_time": 1.0}
PARAMETER_SET = "PaperDefaults"


def ssv_name(component):
    """The component's parameter set inside the package."""
    return f"resources/{PARAMETER_SET}.{component}.ssv"


NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
GENERATION_TOOL = "rip.ssp (rotary inverted pendulum closed loop)"
BASE_UNIT_EXPONENTS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


def _el(parent, tag, **attrib):
    prefix, name = tag.split(":")
    qname = f"{{{NS[prefix]}}}{name}"
    attrib = {k: str(v) for k, v in attrib.items() if v is not None}
    return etree.Element(qname, attrib) if parent is None else etree.SubElement(parent, qname, attrib)


def _unit_of(var):
    if var.unit is not None:
        return var.unit
    return var.declaredType.unit if var.declaredType is not None else None


def _add_type(parent, prefix, var, value=None):
    """Connector type (ssc:Real unit=...) or parameter value (ssv:Real value=... unit=...)."""
    if var.type == "Real":
        _el(parent, f"{prefix}:Real", value=None if value is None else repr(float(value)), unit=_unit_of(var))
    elif var.type == "Enumeration":
        _el(parent, f"{prefix}:Enumeration", value=value, name=var.declaredType.name)
    elif var.type == "Boolean":
        _el(parent, f"{prefix}:Boolean", value=None if value is None else str(bool(value)).lower())
    else:
        _el(parent, f"{prefix}:{var.type}", value=None if value is None else int(value))


class _Units:
    """The FMUs' unit definitions, merged (a name defined twice must agree)."""

    def __init__(self, fmus):
        self.defs = {}
        for f in fmus:
            for u in f.model_description.unitDefinitions:
                b = u.baseUnit
                d = {e: getattr(b, e) for e in BASE_UNIT_EXPONENTS} | {"factor": b.factor, "offset": b.offset}
                if self.defs.setdefault(u.name, d) != d:
                    raise ValueError(f"unit {u.name!r} is defined differently in the two FMUs")
        self.used = []

    def use(self, name):
        if name is not None and name not in self.used:
            if name not in self.defs:
                raise ValueError(f"unit {name!r} has no UnitDefinition in the FMUs")
            self.used.append(name)

    def write(self, parent, prefix):
        units = _el(parent, f"{prefix}:Units")
        for name in self.used:
            d = self.defs[name]
            unit = _el(units, "ssc:Unit", name=name)
            attrib = {e: d[e] for e in BASE_UNIT_EXPONENTS if d[e] != 0}
            if d["factor"] != 1.0:
                attrib["factor"] = repr(d["factor"])
            if d["offset"] != 0.0:
                attrib["offset"] = repr(d["offset"])
            _el(unit, "ssc:BaseUnit", **attrib)


def _xml(root):
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def build(plant_fmu=PLANT_FMU, controller_fmu=CONTROLLER_FMU, parameters=None, reference_fmu=None, description=None):
    """The SSD and SSV documents (bytes) and the FMU sources: {name in zip: bytes or Path}.

    With reference_fmu: the tracking loop, three components (reference, plant, controller)
    and REFERENCE_CONNECTIONS; the default parameters add TRACKING_REFERENCE. description: what
    the parameter sets hold (default: the paper's scenario).
    """
    fmus = {"plant": load(plant_fmu), "controller": load(controller_fmu)}
    connection_list = CONNECTIONS
    system_name = "RotaryInvertedPendulumLoop"
    summary = ("plant outputs theta1 theta2 omega1 omega2 -> controller inputs, controller u -> plant u")
    if parameters is None:
        parameters = paper.ssp_parameters()
        if reference_fmu is not None:
            parameters["reference"] = dict(TRACKING_REFERENCE)
    if reference_fmu is not None:
        fmus = {"reference": load(reference_fmu), **fmus}
        connection_list = REFERENCE_CONNECTIONS
        system_name = "RotaryInvertedPendulumTracking"
        summary += ", reference theta1_ref -> controller theta1_ref"
    units = _Units(fmus.values())
    connected_inputs = {(e, c) for _, _, e, c in connection_list}

    experiments = {(e.startTime, e.stopTime, e.stepSize) for e in (f.model_description.defaultExperiment
                                                                 for f in fmus.values())}
    if len(experiments) != 1:
        raise ValueError(f"the FMUs' default experiments disagree: {experiments}")
    ((start, stop, step),) = experiments

    root = etree.Element(f"{{{NS['ssd']}}}SystemStructureDescription", nsmap=NS)
    for key, value in (("version", "1.0"), ("name", system_name), ("generationTool", GENERATION_TOOL)):
        root.set(key, value)
    system = _el(
        root,
        "ssd:System",
        name=system_name,
        description=f"Rotary inverted pendulum under sampled state feedback u = -K (x - x_ref): {summary}. "
        f"Fixed communication step {float(step):g} s (the FMUs' default experiment).",
    )
    elements = _el(system, "ssd:Elements")
    resources = {}
    enumerations = []
    for name, f in fmus.items():
        source = f"resources/{f.path.name}"
        resources[source] = f.path
        comp = _el(elements, "ssd:Component", name=name, type="application/x-fmu-sharedlibrary", source=source,
                   description=f.model_description.description)
        conns = _el(comp, "ssd:Connectors")
        # Inputs only when connected: fmpy's SSP master requires every input connector to have a connection.
        for var in f.model_description.modelVariables:
            if var.causality == "output" or (var.causality == "input" and (name, var.name) in connected_inputs):
                conn = _el(conns, "ssd:Connector", name=var.name, kind=var.causality, description=var.description)
                _add_type(conn, "ssc", var)
                units.use(_unit_of(var) if var.type == "Real" else None)
        ssv, used_enumerations = _parameter_set(f, name, parameters.get(name, {}), description)
        if ssv is not None:
            # TComponent extends TElement: ParameterBindings follow Connectors.
            bindings = _el(comp, "ssd:ParameterBindings")
            _el(bindings, "ssd:ParameterBinding", type="application/x-ssp-parameter-set", source=ssv_name(name))
            resources[ssv_name(name)] = ssv
        enumerations += [e for e in used_enumerations if e not in enumerations]
    unknown = set(parameters) - set(fmus)
    if unknown:
        raise ValueError(f"parameters for {sorted(unknown)}: the components are {sorted(fmus)}")
    connections = _el(system, "ssd:Connections")
    for s, sc, e, c in connection_list:
        for elem, conn in ((s, sc), (e, c)):
            if conn not in fmus[elem].variables:
                raise ValueError(f"{elem} has no variable {conn!r}")
        _el(connections, "ssd:Connection", startElement=s, startConnector=sc, endElement=e, endConnector=c)
    if enumerations:
        enums = _el(root, "ssd:Enumerations")
        for type_ in enumerations:
            e = _el(enums, "ssc:Enumeration", name=type_.name, description=type_.description)
            for item in type_.items:
                _el(e, "ssc:Item", name=item.name, value=int(item.value))
    units.write(root, "ssd")
    _el(root, "ssd:DefaultExperiment", startTime=repr(float(start)), stopTime=repr(float(stop)))
    return {"SystemStructure.ssd": _xml(root), **resources}


def _parameter_set(f, component, values, description=None):
    """One component's .ssv (names are the FMU's own) and the enumeration types it uses.

    None when there is nothing to set. An Enumeration equal to the FMU's start value
    is left out: Ecos and libcosim cannot read ssv:Enumeration (see the module doc).
    """
    units = _Units([f])
    root = etree.Element(f"{{{NS['ssv']}}}ParameterSet", nsmap={"ssv": NS["ssv"], "ssc": NS["ssc"]})
    root.set("version", "1.0")
    root.set("name", PARAMETER_SET)
    if description is None:
        description = ("a square wave of +-30 deg on the arm, period 8 s, from t = 1 s" if component == "reference"
                       else "Kamarudin et al. 2024: Table 2, x0 = [0, 0.1, 0, 0], discrete LQR Q3 = "
                       "diag(100, 20, 10, 1), R = 1, Ts = 1 ms; FSF poles -2+-1j, -5+-3j for design = pole_placement")
    root.set("description", f"{component}: {description}")
    root.set("generationTool", GENERATION_TOOL)
    params = _el(root, "ssv:Parameters")
    enumerations = []
    for name, value in values.items():
        var = f.variables.get(name)
        if var is None or var.causality not in ("parameter", "input"):
            raise ValueError(f"{component}.{name} is not a parameter of {f.path.name}")
        if var.type == "Enumeration":
            if f.enumeration_value(name, value) == int(var.start):  # also checks the item name
                continue
            if var.declaredType not in enumerations:
                enumerations.append(var.declaredType)
        p = _el(params, "ssv:Parameter", name=name)
        _add_type(p, "ssv", var, value)
        if var.type == "Real":
            units.use(_unit_of(var))
    if len(params) == 0:
        return None, []
    if units.used:
        units.write(root, "ssv")
    return _xml(root), enumerations


def write(out=SSP, plant_fmu=PLANT_FMU, controller_fmu=CONTROLLER_FMU, parameters=None, reference_fmu=None,
          description=None):
    """Write the .ssp (a zip with fixed timestamps, so equal inputs give equal bytes)."""
    files = build(plant_fmu, controller_fmu, parameters, reference_fmu, description)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, content in files.items():
            data = content.read_bytes() if isinstance(content, Path) else content
            info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, data)
    out.write_bytes(buffer.getvalue())
    return out


def fmpy_parameter_set(ssp):
    """The components' bound parameter sets as one set for simulate_ssp(parameter_set=...).

    simulate_ssp takes system-level names ('plant.m1'): each component's
    parameters get its name as prefix. The .ssv gives an enumeration parameter
    by item name (SSP 1.0), but fmpy's set_value applies int() to it: replace
    each name by its value from the SSD's Enumerations.
    """
    from fmpy.ssp.ssd import ParameterSet, read_ssd

    ssd = read_ssd(str(ssp))
    with zipfile.ZipFile(ssp) as zf:
        tree = etree.fromstring(zf.read("SystemStructure.ssd"))
    items = {}
    for item in tree.iterfind("ssd:Enumerations/ssc:Enumeration/ssc:Item", NS):
        items[item.get("name")] = item.get("value")
    parameter_set = ParameterSet(name=PARAMETER_SET)
    for component in ssd.system.elements:
        for binding in component.parameterBindings:
            for values in binding.parameterValues:
                for p in values.parameters:
                    p.name = f"{component.name}.{p.name}"
                    if p.type == "Enumeration":
                        p.value = items[p.value]
                    parameter_set.parameters.append(p)
    return parameter_set


def main(argv=None):
    from .sweep import output_folder

    parser = argparse.ArgumentParser(prog="python -m rip.ssp", description=__doc__.split("\n\n")[0])
    parser.add_argument("--plant", default=PLANT_FMU, type=Path, help="plant FMU (default: %(default)s)")
    parser.add_argument("--controller", default=CONTROLLER_FMU, type=Path, help="controller FMU (default: %(default)s)")
    parser.add_argument("--reference", type=Path,
                        help=f"arm reference FMU for --tracking (default: {REFERENCE_FMU})")
    parser.add_argument("--tracking", action="store_true",
                        help="the three-FMU tracking loop (reference -> controller theta1_ref)")
    parser.add_argument("--out", default=None, type=Path,
                        help=f"SSP to write (default: {SSP} or, with --tracking, {TRACKING_SSP})")
    args = parser.parse_args(argv)
    if args.reference is not None and not args.tracking:
        parser.error("--reference is the arm reference FMU of the tracking loop: give --tracking too")
    reference = (args.reference or REFERENCE_FMU) if args.tracking else None
    fmus = [("--plant", args.plant), ("--controller", args.controller)]
    for option, path in fmus + ([("--reference", reference)] if reference else []):
        if not Path(path).is_file():
            parser.error(f"{option} {path}: no such file (the built FMUs are in dist/: ./scripts/build)")
    out = args.out or (TRACKING_SSP if args.tracking else SSP)
    output_folder(parser, "--out", out, file=True)
    out = write(out, args.plant, args.controller, reference_fmu=reference).resolve()
    print(f"wrote {out.relative_to(ROOT) if out.is_relative_to(ROOT) else out}")


if __name__ == "__main__":
    main()
