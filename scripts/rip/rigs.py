"""Rig presets: the physical parameters of the rigs users own, mapped onto the FMUs' parameters.

    from rip import rigs
    rigs.RIGS["qube-servo-2"].plant          # {"Rm": 8.4, "Kt": 0.042, ...}
    plant, controller = rigs.parameters("qube-servo-2")   # or a path to a .ssv parameter set

A preset sets the plant and the controller's design model alike (the design then matches the
rig), the amplifier's voltage limit (plant.u_sat and controller.u_max) and the encoders
(plant.encoder_counts). Each rig is written out as an SSP parameter set, dist/rigs/NAME.ssv
(names `plant.X` and `controller.X`), and as an SSP of the loop, dist/rigs/NAME.ssp, by
`python -m rip.rigs` (scripts/build). docs/rigs.md gives the sources and the mapping of each
source's quantities onto the FMU's parameters.
"""

import argparse
import math
from dataclasses import dataclass, field
from pathlib import Path

from lxml import etree

from .master import DIST, ROOT

RIGS_DIR = DIST / "rigs"
# The physical parameters that both the plant and the controller's design model carry.
PHYSICAL = ("l1", "J1", "m2", "c2", "J2", "Rm", "Kb", "Kt", "g", "b1", "b2", "J2_long", "J2_cross")
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"


@dataclass(frozen=True)
class Rig:
    title: str
    source: str
    physical: dict  # PHYSICAL name -> value
    u_limit: float  # amplifier voltage limit (V); inf: none
    encoder_counts: int  # counts per revolution of both encoders; 0: not quantized
    notes: tuple = field(default=())

    @property
    def plant(self):
        values = dict(self.physical)
        if math.isfinite(self.u_limit):
            values["u_sat"] = self.u_limit
        if self.encoder_counts:
            values["encoder_counts"] = self.encoder_counts
        return values

    @property
    def controller(self):
        values = dict(self.physical)
        if math.isfinite(self.u_limit):
            values["u_max"] = self.u_limit
        return values


def _qube(rm, k, arm_inertia, b1, b2, g):
    mp, lp = 0.024, 0.129
    return {
        "l1": 0.085,
        "J1": arm_inertia,
        "m2": mp,
        "c2": lp / 2,
        "J2": mp * lp**2 / 12,
        "Rm": rm,
        "Kb": k,
        "Kt": k,
        "g": g,
        "b1": b1,
        "b2": b2,
        # a thin rod: no inertia about its long axis, about its cross axis as about its swing axis
        "J2_long": 0.0,
        "J2_cross": mp * lp**2 / 12,
    }


_SRV02_KG, _SRV02_ETA_G, _SRV02_ETA_M, _SRV02_K = 70.0, 0.90, 0.69, 7.68e-3

RIGS = {
    "paper": Rig(
        title="The paper's rig (Kamarudin et al., IJIE 16(5), 2024, Table 2)",
        source="Kamarudin et al. 2024, Table 2 (g = 9.8, no friction, no voltage limit, ideal sensors): the FMUs' "
               "defaults",
        physical={"l1": 0.16, "J1": 0.00215058, "m2": 0.022, "c2": 0.08, "J2": 0.00018773, "Rm": 2.5604,
                  "Kb": 0.01826, "Kt": 0.01826, "g": 9.8, "b1": 0.0, "b2": 0.0, "J2_long": 0.0, "J2_cross": 0.0},
        u_limit=math.inf,
        encoder_counts=0,
    ),
    "qube-servo-2": Rig(
        title="Quanser QUBE-Servo 2 with the rotary pendulum module",
        source="Quanser's QUBE-Servo 2 courseware parameter file (qube2_rotpen_param.m): Rm 8.4 ohm, "
               "kt = km = 0.042, arm 0.095 kg and 0.085 m with Jr = mr Lr^2/12, pendulum 0.024 kg and 0.129 m "
               "with Jp = mp Lp^2/12, damping Dr 0.0015 and Dp 0.0005 N.m.s/rad, g 9.81; 2048-count encoders; "
               "the courseware's 10 V limit",
        physical=_qube(8.4, 0.042, 0.095 * 0.085**2 / 12, 0.0015, 0.0005, 9.81),
        u_limit=10.0,
        encoder_counts=2048,
        notes=("The motor rotor (4.0e-6 kg.m^2) and the hub (about 0.6e-6 kg.m^2) are left out of J1, as in "
               "the source.",),
    ),
    "qube-servo-3": Rig(
        title="Quanser QUBE-Servo 3 with the rotary pendulum module",
        source="Quanser Academic Resources, QUBE-Servo 3 rotary pendulum parameter file (qube3_rotpen_param.m): "
               "Rm 7.5 ohm, kt = km = 0.0422, arm 0.095 kg and 0.085 m with Jr = mr r^2/3 about the pivot, "
               "br 1e-3; pendulum 0.024 kg and 0.129 m, l = Lp/2, Jp = mp Lp^2/3 about the pivot, bp 5e-5 "
               "(damping tuned heuristically by Quanser), g 9.81",
        physical=_qube(7.5, 0.0422, 0.095 * 0.085**2 / 3, 1e-3, 5e-5, 9.81),
        u_limit=10.0,
        encoder_counts=2048,
        notes=("The voltage limit and the encoder resolution were not found in the sources searched: the "
               "QUBE-Servo 2's 10 V and 2048 counts are assumed.",
               "J2 is the pendulum's inertia about its centre of mass: Jp - mp l^2 = mp Lp^2/12."),
    ),
    "srv02-rotpen": Rig(
        title="Quanser SRV02 servo (high gear) with the ROTPEN rotary pendulum",
        source="SRV02 and ROTPEN user manuals' values as quoted in public course files: Rm 2.6 ohm, "
               "kt = km = 7.68e-3, gear ratio 70, efficiencies eta_g 0.90, eta_m 0.69; arm 0.257 kg, 0.216 m "
               "pivot to tip, J 2.0e-3 kg.m^2 about the pivot, Br 0.0024; pendulum 0.127 kg, 0.337 m, centre "
               "of mass 0.156 m, J 1.2e-3 kg.m^2 about its centre of mass, Bp 0.0024; 4096-count encoders; "
               "g 9.81; a 10 V limit",
        physical={"l1": 0.216, "J1": 2.0e-3, "m2": 0.127, "c2": 0.156, "J2": 1.2e-3, "Rm": 2.6,
                  "Kb": _SRV02_KG * _SRV02_K, "Kt": _SRV02_ETA_G * _SRV02_ETA_M * _SRV02_KG * _SRV02_K,
                  "g": 9.81, "b1": 0.0024, "b2": 0.0024, "J2_long": 0.0, "J2_cross": 1.2e-3},
        u_limit=10.0,
        encoder_counts=4096,
        notes=("The original manuals were not found; the values are those quoted in several public course "
               "files, which agree.",
               "The gearbox folds into the FMU's motor constants: Kt = eta_g eta_m Kg kt, Kb = Kg km.",
               "The SRV02's own equivalent inertia (rotor and gears reflected to the load) is not in the quoted "
               "values and is left out of J1: identify J1 on your rig (python -m rip identify).",
               "The 10 V limit is assumed (the power amplifier's range is not in the quoted values)."),
    ),
}


def is_ssv(rig):
    return str(rig).endswith(".ssv")


def parameters(rig):
    """(plant values, controller values) of a preset name or a .ssv parameter set file."""
    if isinstance(rig, Rig):
        return rig.plant, rig.controller
    if is_ssv(rig):
        return read_ssv(rig)
    if rig not in RIGS:
        import difflib

        close = difflib.get_close_matches(str(rig), RIGS, n=3)
        hint = f" (did you mean {', '.join(close)}?)" if close else ""
        raise ValueError(f"rig {rig!r}: not a preset{hint}; the presets are {', '.join(RIGS)}, or give a .ssv file")
    return RIGS[rig].plant, RIGS[rig].controller


def describe(rig):
    """(title, source) for the report."""
    if is_ssv(rig):
        root = etree.parse(str(rig)).getroot()
        return root.get("name") or Path(rig).stem, root.get("description") or f"parameter set {rig}"
    r = RIGS[rig] if not isinstance(rig, Rig) else rig
    return r.title, r.source


def ssv_document(name, description, plant, controller):
    """An SSP 1.0 parameter set with the names plant.X and controller.X (bytes)."""
    root = etree.Element(f"{{{SSV_NS}}}ParameterSet", nsmap={"ssv": SSV_NS})
    root.set("version", "1.0")
    root.set("name", name)
    root.set("description", description)
    root.set("generationTool", "rip.rigs")
    params = etree.SubElement(root, f"{{{SSV_NS}}}Parameters")
    for component, values in (("plant", plant), ("controller", controller)):
        for key, value in values.items():
            p = etree.SubElement(params, f"{{{SSV_NS}}}Parameter", name=f"{component}.{key}")
            if isinstance(value, bool):
                etree.SubElement(p, f"{{{SSV_NS}}}Boolean", value=str(value).lower())
            elif isinstance(value, int):
                etree.SubElement(p, f"{{{SSV_NS}}}Integer", value=str(value))
            else:
                etree.SubElement(p, f"{{{SSV_NS}}}Real", value=repr(float(value)))
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


# The SSV value kinds a rig file may use: how each is read, and what its text must be.
SSV_KINDS = {
    "Real": (float, "a number"),
    "Integer": (int, "a whole number"),
    "Boolean": (lambda s: {"true": True, "false": False}[s], "true or false"),
}


def read_ssv(path):
    """(plant values, controller values) of a parameter set written by ssv_document (or by hand:
    Real, Integer and Boolean values named plant.X or controller.X)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"rig {str(path)!r}: no such parameter set file")
    try:
        root = etree.parse(str(path)).getroot()
    except etree.XMLSyntaxError as e:
        raise ValueError(f"rig {path}: not a valid XML file ({e})") from None
    if root.tag != f"{{{SSV_NS}}}ParameterSet":
        raise ValueError(f"rig {path}: not an SSP parameter set (its root is {root.tag})")
    out = {"plant": {}, "controller": {}}
    for p in root.iterfind(f"{{{SSV_NS}}}Parameters/{{{SSV_NS}}}Parameter"):
        name = p.get("name", "")
        component, _, variable = name.partition(".")
        if component not in out or not variable:
            raise ValueError(f"rig {path}: parameter {name!r} must be named plant.NAME or controller.NAME")
        values = [v for v in p if isinstance(v.tag, str)]  # elements, not comments
        if len(values) != 1:
            raise ValueError(f"rig {path}: parameter {name!r} must hold one Real, Integer or Boolean value, "
                             f"not {len(values)} elements")
        kind, text = etree.QName(values[0]).localname, values[0].get("value")
        read, what = SSV_KINDS.get(kind, (None, None))
        if read is None:
            raise ValueError(f"rig {path}: parameter {name!r} has a {kind} value; only Real, Integer and Boolean "
                             f"values are read")
        if text is None:
            raise ValueError(f"rig {path}: parameter {name!r}: its {kind} element has no value attribute")
        try:
            out[component][variable] = read(text)
        except (KeyError, TypeError, ValueError):
            raise ValueError(f"rig {path}: parameter {name!r}: {kind} value={text!r} is not {what}") from None
    return out["plant"], out["controller"]


def write_all(out_dir=RIGS_DIR):
    """dist/rigs/NAME.ssv and dist/rigs/NAME.ssp (the loop with the rig and its discrete LQR Q3)."""
    from . import paper, ssp

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for name, rig in RIGS.items():
        ssv = out_dir / f"{name}.ssv"
        ssv.write_bytes(ssv_document(name, f"{rig.title}. Source: {rig.source}", rig.plant, rig.controller))
        loop = paper.ssp_parameters()
        loop["plant"].update(rig.plant)
        loop["controller"].update(rig.controller)
        written += [ssv, ssp.write(out_dir / f"{name}.ssp", parameters=loop, description=f"{name}: {rig.title}")]
    return written


def main(argv=None):
    from .sweep import output_folder

    parser = argparse.ArgumentParser(prog="python -m rip.rigs", description="Write the rig presets as SSP "
                                     "parameter sets (NAME.ssv) and SSPs of the loop (NAME.ssp).")
    parser.add_argument("--out", type=Path, default=RIGS_DIR, help="folder (default: %(default)s)")
    args = parser.parse_args(argv)
    output_folder(parser, "--out", args.out)
    for path in write_all(args.out):
        path = path.resolve()
        print(f"wrote {path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}")


if __name__ == "__main__":
    main()
