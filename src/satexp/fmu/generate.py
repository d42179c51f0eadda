"""Generate and compile an FMI 2.0 co-simulation FMU of one case (``satexp fmu``).

Ch. 5 of the dissertation packages the compensator as Simulink S-functions
(Table 5.1: mdlInitializeSizes, mdlOutputs, mdlDerivatives) so that other
engineers can drop it into their models.  This module does the same for
any FMI importer (Simulink, OpenModelica, Dymola, FMPy):

* :func:`case_inputs` resolves a case exactly as ``satexp run`` does (spec,
  ``--set`` overrides, seed) and draws its first-layer weights;
* :func:`model_source` writes ``sx_model.c``: the resolved ``sx_params`` as a
  C99 initializer (hex floats: exact), the weights, the reference table
  (closed loop) and the variable table;
* :func:`model_description` writes ``modelDescription.xml``;
* :func:`build_fmu` compiles ``sx_fmi2.c`` + ``sx_model.c`` + the core
  (``csrc/sx_*.c``) with the binding's flags (``-ffp-contract=off``) into
  ``binaries/linux64/<id>.so`` and zips the FMU with ``sources/`` (and a
  ``buildDescription.xml``) and the resolved spec in ``resources/``.

Where the C sources come from (:func:`c_sources`): in a checkout, ``csrc/``
and ``src/satexp/fmu/``; in an installed wheel, the copy of ``csrc/`` that
``setup.py`` puts in ``satexp/_csrc/`` and the package data of
``satexp.fmu``.  The FMI headers are FMPy's (``fmpy/c-code``), not vendored.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import platform
import shlex
import shutil
import subprocess
import tempfile
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np

from ..core.params import Params
from ..core.signals import catalogue
from ..core.weights import Weights, weights_for
from ..errors import SatexpError

PARTS = ("closed-loop", "controller")
"""What the FMU holds: the whole loop (reference inside), or the controller alone."""

HERE = Path(__file__).resolve().parent
PKG = HERE.parent

WRAPPER_FILES = ("sx_fmi2.c", "sx_fmu_model.h")


# --------------------------------------------------------------- sources
def c_sources() -> Path:
    """The directory holding the C core: ``satexp.h`` and ``sx_*.c``.

    Returns
    -------
    Path
        ``satexp/_csrc`` of an installed wheel, else ``csrc/`` of the checkout.

    Raises
    ------
    SatexpError
        Neither is there.
    """
    for d in (PKG / "_csrc", PKG.parents[1] / "csrc"):
        if (d / "satexp.h").is_file() and list(d.glob("sx_*.c")):
            return d
    raise SatexpError(f"the C core's sources are not installed (looked in {PKG / '_csrc'} and "
                      f"{PKG.parents[1] / 'csrc'}); reinstall satexp from its sdist or a checkout")


def fmi_headers() -> Path:
    """FMPy's copy of the FMI 2.0 headers (``fmi2Functions.h`` etc.).

    Raises
    ------
    SatexpError
        FMPy is not installed.
    """
    try:
        import fmpy
    except ImportError:
        raise SatexpError("satexp fmu needs the FMI 2.0 headers that FMPy ships: pip install fmpy") from None
    d = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (d / "fmi2Functions.h").is_file():
        raise SatexpError(f"FMPy at {d.parent} has no c-code/fmi2Functions.h; pip install -U fmpy")
    return d


def compiler() -> list[str]:
    """The C compiler: ``$CC`` or ``cc``.

    Raises
    ------
    SatexpError
        None found.
    """
    cc = shlex.split(os.environ.get("CC", "") or "cc")
    if not shutil.which(cc[0]):
        raise SatexpError(f"no C compiler {cc[0]!r} found: install one (build-essential) or set CC")
    return cc


CORE_FLAGS = ("-std=c99", "-O2", "-ffp-contract=off")
"""Default flags: those of the binding (``engines/_build_ffi.py``, which cannot be imported from a
wheel: it looks for ``csrc/`` at import)."""


def core_flags() -> list[str]:
    """The flags the binding compiles the core with: ``$SATEXP_CFLAGS`` or :data:`CORE_FLAGS`,
    always with ``-ffp-contract=off`` (no FMA contraction: bit for bit with ``satexp run``)."""
    flags = shlex.split(os.environ.get("SATEXP_CFLAGS", "")) or list(CORE_FLAGS)
    return flags if "-ffp-contract=off" in flags else [*flags, "-ffp-contract=off"]


# ---------------------------------------------------------------- a case
@dataclass
class Case:
    """One resolved case: what the generated C holds.

    Attributes
    ----------
    experiment, case : str
    seed : int or "appendix"
    params : Params
    weights : Weights
    ref : ndarray, shape (n_samples, nref)
        The reference rows of :func:`satexp.core.trajectory.reference_rows`.
    spec : dict
        The resolved spec of this case (``resources/spec.json``).
    """

    experiment: str
    case: str
    seed: int | str
    params: Params
    weights: Weights
    ref: np.ndarray
    spec: dict[str, Any]


def case_inputs(experiment: str, case: str, seed: int | str | None = None, sets: list[str] | None = None) -> Case:
    """Resolve ``experiment``/``case`` as ``satexp run`` does and draw its weights.

    Parameters
    ----------
    experiment : str
    case : str
    seed : int or "appendix", optional
        Default: the spec's seed.
    sets : list of str
        ``--set`` overrides.

    Returns
    -------
    Case

    Raises
    ------
    SatexpError
        Unknown experiment or case, bad override: one line.
    """
    from ..core.trajectory import reference_rows
    from ..experiments import load_experiment
    from ..runs import make_request

    spec = load_experiment(experiment)
    if case not in spec.cases:
        raise SatexpError(f"{spec.path.name}: no case {case!r}; the cases are {', '.join(spec.cases)}")
    req = make_request(spec, seed=seed, engine="c", cases=[case], sets=list(sets or []))
    p = req.cases[case]
    d = req.spec_dict()
    d["meta"] = {k: v for k, v in d["meta"].items() if k != "spec_file"}
    return Case(req.experiment, case, req.seed, p, weights_for(p, req.seed), reference_rows(p), d)


# ------------------------------------------------------------- variables
@dataclass
class Var:
    """One FMI variable (its value reference is its index)."""

    name: str
    kind: str  # output | x | ref | param
    index: int
    description: str
    c_expr: str = ""  # output: value from (s, sim); param: lvalue on p
    start: float = 0.0
    lo: float = -math.inf  # parameters: domain lower bound (-inf: any finite value)
    lo_open: bool = False


def _sample_fields() -> dict[str, int]:
    from ..engines.cbinding import ffi

    return {name: (f.type.length if f.type.kind == "array" else 0) for name, f in ffi.typeof("sx_sample").fields}


CONTROLLER_OUTPUTS = ("u", "nn_out", "tau", "nn_wnorm", "u_F", "tau_F", "nnf_out")
"""Outputs of the controller FMU (those the configuration has)."""


def _outputs(p: Params, part: str) -> list[Var]:
    fields = _sample_fields()
    infos = catalogue(p)
    if part == "controller":
        infos = [i for i in infos if i.name in CONTROLLER_OUTPUTS]
    out: list[Var] = []
    for info in infos:
        vector = info.width > 1 or info.name in ("nn_W", "nnf_W")
        for i, label in enumerate(info.labels):
            name = f"{info.name}[{i + 1}]" if vector else info.name
            if info.name == "nn_W":
                expr = f"sx_sim_weights(sim)[{i}]"
            elif info.name == "nnf_W":
                expr = f"sx_sim_weights_F(sim)[{i}]"
            elif fields[info.name]:
                expr = f"s->{info.name}[{i}]"
            else:
                expr = f"s->{info.name}"
            desc = f"{label} [{info.unit}]: {info.doc} (entity /<case>/{info.block}/{info.entity})"
            out.append(Var(name, "output", len(out), desc, expr))
    return out


def _params(p: Params) -> list[Var]:
    """The gains and rates, as fixed FMI parameters with their domains (those of satexp's spec check)."""
    nj = p.nj
    fin = -math.inf
    rows: list[tuple[str, str, str, float, bool]] = []  # fmi name, C lvalue, description, lo, open
    for j in range(nj):
        rows.append((f"controller.Kv[{j + 1}]", f"p->controller.Kv[{j}]", "Kv, gain of r (3.9)/(4.7)", fin, False))
    lams = 1 if p.controller.law == "brunovsky" else nj
    for j in range(lams):
        rows.append((f"controller.lam[{j + 1}]", f"p->controller.lam[{j}]",
                     "K = [lam1, 1] of r = K^T e (3.4)" if lams == 1 and nj == 1 else "Lambda diag (4.3)", fin, False))
    rows.append(("controller.fM", "p->controller.fM", "bound of the robust term (3.17)/(4.14)", fin, False))
    rows.append(("controller.tauM", "p->controller.tauM", "bound of the robust term (4.14)", fin, False))
    if p.controller.law == "pid":
        for j in range(nj):
            rows.append((f"controller.Ki[{j + 1}]", f"p->controller.Ki[{j}]", "integral gain (Sec. 1.2)", 0.0, False))
        rows.append(("controller.Tt", "p->controller.Tt", "tracking time constant T_t (Sec. 1.2)", 0.0, True))
        rows.append(("controller.Kdz", "p->controller.Kdz", "dead-zone gain of the limited integrator (Fig. 1.3)",
                     0.0, True))
    rows.append(("nn.S", "p->nn.S", "learning rate S (3.18)/(4.15)/(6.23)", 0.0, False))
    rows.append(("nn.k", "p->nn.k", "e-modification gain k (3.18)/(4.15)/(6.23)", 0.0, False))
    if p.nfast:
        rows.append(("nnf.S", "p->nnf.S", "NN_F learning rate Gamma (6.35)", 0.0, False))
        rows.append(("nnf.k", "p->nnf.k", "NN_F e-modification gain h (6.35)", 0.0, False))
        for i in range(4):
            rows.append((f"fast.KF[{i + 1}]", f"p->fast.KF[{i}]", "K_F of the fast loop (6.30)", fin, False))
        rows.append(("fast.epsM", "p->fast.epsM", "bound of the fast robust term (6.34)", 0.0, False))
    rows.append(("actuator.tau_max", "p->actuator.tau_max", "upper limit (1.1); > tau_min", fin, False))
    rows.append(("actuator.tau_min", "p->actuator.tau_min", "lower limit (1.1); < tau_max", fin, False))
    rows.append(("actuator.slope", "p->actuator.slope", "slope m of (1.1)", 0.0, True))
    flat = p.to_dict()

    def value(fmi: str) -> float:
        base, _, idx = fmi.partition("[")
        block, key = base.split(".")
        v = flat[block][key]
        return float(v[int(idx[:-1]) - 1]) if idx else float(v)

    return [Var(n, "param", i, d, e, value(n), lo, op) for i, (n, e, d, lo, op) in enumerate(rows)]


def variables(c: Case, part: str) -> list[Var]:
    """Every FMI variable of the FMU, value reference = position.

    Parameters
    ----------
    c : Case
    part : {"closed-loop", "controller"}

    Returns
    -------
    list of Var
    """
    from ..engines.cbinding import CoreSim, ffi, lib

    p = c.params
    out = _outputs(p, part)
    ins: list[Var] = []
    if part == "controller":
        sim = CoreSim(p, c.weights)
        z = sim.sizes
        x0 = sim.state()[: z.nx]
        cp = sim._cp
        for i in range(z.nx):
            lab = lib.sx_state_label(cp, i)
            label = ffi.string(lab).decode() if lab != ffi.NULL else f"x{i + 1}"
            ins.append(Var(f"x[{i + 1}]", "x", i, f"measured plant state {label}", start=float(x0[i])))
        nj = p.nj
        names = [f"yd[{j + 1}]" for j in range(nj)] + [f"yd_dot[{j + 1}]" for j in range(nj)] + \
                [f"yd_ddot[{j + 1}]" for j in range(nj)]
        docs = ["desired output y_d", "its derivative y_d'", "its second derivative y_d''"]
        for i, n in enumerate(names):
            ins.append(Var(n, "ref", i, f"reference row: {docs[i // nj]} (3.2)/(4.2)", start=float(c.ref[0, i])))
    pars = _params(p)
    allv = out + ins + pars
    return allv


# ------------------------------------------------------------- C source
def c_double(x: float) -> str:
    """A C99 literal for ``x`` that reads back bit for bit (hex float, or HUGE_VAL/NAN)."""
    x = float(x)
    if math.isnan(x):
        return "NAN"
    if math.isinf(x):
        return "HUGE_VAL" if x > 0 else "-HUGE_VAL"
    return x.hex()


def _c_struct(cdata: Any, ctype: Any, indent: str) -> str:
    parts = []
    for name, f in ctype.fields:
        t = f.type
        v = getattr(cdata, name)
        if t.kind == "struct":
            parts.append(f".{name} = {_c_struct(v, t, indent + '    ')}")
        elif t.kind == "array":
            if t.item.kind == "primitive" and t.item.cname == "double":
                parts.append(f".{name} = {{{', '.join(c_double(v[i]) for i in range(t.length))}}}")
            else:
                parts.append(f".{name} = {{{', '.join(str(int(v[i])) for i in range(t.length))}}}")
        elif t.kind == "primitive" and t.cname == "double":
            parts.append(f".{name} = {c_double(v)}")
        else:  # int, enum
            parts.append(f".{name} = {int(v)}")
    inner = (",\n" + indent + "    ").join(parts)
    return "{\n" + indent + "    " + inner + "\n" + indent + "}"


def params_initializer(p: Params, noise_seed: int = 0) -> str:
    """``sx_params`` of ``p`` as a C99 designated initializer, walked from the C type (cffi).

    ``noise_seed``: the run's seed for the sensor's stream where ``sensor.seed = -1`` (as the binding)."""
    from ..core.params import sensor_seed
    from ..engines.cbinding import ffi, to_c_params

    cp = to_c_params(p)
    cp.sensor.seed = sensor_seed(p, noise_seed)
    return _c_struct(cp[0], ffi.typeof("sx_params"), "")


def _c_array(name: str, a: np.ndarray, per_line: int = 4) -> str:
    flat = np.ascontiguousarray(a, dtype=np.float64).ravel()
    if flat.size == 0:
        return f"/* {name}: empty */\n"
    lines = [", ".join(c_double(x) for x in flat[i : i + per_line]) for i in range(0, flat.size, per_line)]
    return f"static const double {name}[{flat.size}] = {{\n    " + ",\n    ".join(lines) + "\n};\n"


def model_source(c: Case, part: str, vars_: list[Var], guid: str) -> str:
    """The text of ``sx_model.c`` for :data:`sxm_the_model` (see ``sx_fmu_model.h``).

    Parameters
    ----------
    c : Case
    part : {"closed-loop", "controller"}
    vars_ : list of Var
    guid : str

    Returns
    -------
    str
    """
    w = c.weights
    nfast = c.params.nfast
    arrays = {"sxm_V": w.V, "sxm_v0": w.v0, "sxm_W0": w.W0}
    if nfast:
        arrays.update({"sxm_VF": w.VF, "sxm_vF0": w.vF0, "sxm_WF0": w.WF0})
    if part == "closed-loop":
        arrays["sxm_ref"] = c.ref
    body = [f"/* Generated by satexp fmu: experiment {c.experiment}, case {c.case}, seed {c.seed}, part {part}.",
            " * Do not edit: rebuild with `satexp fmu`. */",
            "#include <math.h>", "#include <stddef.h>", '#include "satexp.h"', '#include "sx_fmu_model.h"', "",
            "static const sx_params sxm_params = " + params_initializer(c.params, getattr(c.weights, "noise_seed", 0)) + ";", ""]
    for name, a in arrays.items():
        body.append(_c_array(name, a))

    def ptr(name: str) -> str:
        return name if name in arrays and np.asarray(arrays[name]).size else "NULL"

    body.append("static double sxm_output(const sx_sample *s, const sx_sim *sim, int i)\n{")
    body.append("    (void)s; (void)sim;\n    switch (i) {")
    for v in vars_:
        if v.kind == "output":
            body.append(f"    case {v.index}: return {v.c_expr};")
    body.append("    default: return NAN;\n    }\n}\n")
    body.append("static double *sxm_param(sx_params *p, int i)\n{\n    switch (i) {")
    for v in vars_:
        if v.kind == "param":
            body.append(f"    case {v.index}: return &{v.c_expr};")
    body.append("    default: return &p->dt;\n    }\n}\n")
    kinds = {"output": "SXM_OUTPUT", "x": "SXM_IN_X", "ref": "SXM_IN_REF", "param": "SXM_PARAM"}
    body.append("static const sxm_var sxm_vars[] = {")
    for v in vars_:
        body.append(f"    {{{kinds[v.kind]}, {v.index}, {json.dumps(v.name)}, {c_double(v.lo)}, "
                    f"{int(v.lo_open)}, {c_double(v.start)}}},")
    body.append("};\n")
    nrows = c.ref.shape[0] if part == "closed-loop" else 0
    body.append("const sxm_model sxm_the_model = {")
    body.append(f"    {'SXM_CLOSED_LOOP' if part == 'closed-loop' else 'SXM_CONTROLLER'}, {json.dumps(guid)}, "
                "&sxm_params,")
    body.append(f"    {ptr('sxm_V')}, {ptr('sxm_v0')}, {ptr('sxm_VF')}, {ptr('sxm_vF0')}, "
                f"{ptr('sxm_W0')}, {ptr('sxm_WF0')},")
    body.append(f"    {ptr('sxm_ref')}, {nrows}L,")
    body.append(f"    sxm_vars, {len(vars_)}, sxm_output, sxm_param")
    body.append("};\n")
    return "\n".join(body)


# ----------------------------------------------------------- XML files
def model_identifier(c: Case, part: str) -> str:
    """A C identifier naming the FMU's library: ``satexp_<experiment>_<case>_<part>``."""
    raw = f"satexp_{c.experiment}_{c.case}_{part}"
    return "".join(ch if ch.isalnum() else "_" for ch in raw)


def _num(x: float) -> str:
    return repr(float(x))


def model_description(c: Case, part: str, vars_: list[Var], guid: str, ident: str, sources: list[str]) -> str:
    """``modelDescription.xml`` (FMI 2.0, co-simulation).

    Parameters
    ----------
    c : Case
    part : {"closed-loop", "controller"}
    vars_ : list of Var
    guid, ident : str
    sources : list of str
        File names under ``sources/`` to compile (FMI 2.0 ``SourceFiles``).

    Returns
    -------
    str
    """
    from .._version import __version__

    p = c.params
    what = ("plant + tracking law + NN compensator + actuator, reference inside; outputs every signal of the case"
            if part == "closed-loop" else
            "tracking law + NN compensator + the controller's actuator model; inputs: measured plant state and "
            "reference row")
    desc = f"satexp {c.experiment}/{c.case} (seed {c.seed}), {part}: {what}. Gao (2005), Ch. 5."
    out = ['<?xml version="1.0" encoding="UTF-8"?>',
           f'<fmiModelDescription fmiVersion="2.0" modelName={quoteattr(f"{c.experiment}.{c.case}.{part}")} '
           f'guid={quoteattr(guid)} description={quoteattr(desc)} generationTool={quoteattr("satexp " + __version__)} '
           'variableNamingConvention="structured" numberOfEventIndicators="0">',
           f'  <CoSimulation modelIdentifier="{ident}" canHandleVariableCommunicationStepSize="false" '
           'canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" '
           'canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="false" '
           'canGetAndSetFMUstate="true" canSerializeFMUstate="false" providesDirectionalDerivative="false">',
           "    <SourceFiles>"]
    out += [f'      <File name="{s}"/>' for s in sources]
    out += ["    </SourceFiles>", "  </CoSimulation>",
            "  <LogCategories>",
            '    <Category name="logStatusError" description="errors: refused parameters, divergence, calls out of order"/>',
            '    <Category name="logEvents" description="instantiation details (loggingOn)"/>',
            "  </LogCategories>",
            f'  <DefaultExperiment startTime="0.0" stopTime="{_num(p.t_final)}" stepSize="{_num(p.dt)}"/>',
            "  <ModelVariables>"]
    for vr, v in enumerate(vars_):
        attrs = f'name={quoteattr(v.name)} valueReference="{vr}" description={quoteattr(v.description)}'
        if v.kind == "output":
            out.append(f'    <ScalarVariable {attrs} causality="output" variability="continuous" initial="calculated">')
            out.append("      <Real/>")
        elif v.kind in ("x", "ref"):
            out.append(f'    <ScalarVariable {attrs} causality="input" variability="continuous">')
            out.append(f'      <Real start="{_num(v.start)}"/>')
        else:
            lo = "" if v.lo == -math.inf or v.lo_open else f' min="{_num(v.lo)}"'
            out.append(f'    <ScalarVariable {attrs} causality="parameter" variability="fixed" initial="exact">')
            out.append(f'      <Real start="{_num(v.start)}"{lo}/>')
        out.append("    </ScalarVariable>")
    out.append("  </ModelVariables>")
    out.append("  <ModelStructure>")
    outs = [i + 1 for i, v in enumerate(vars_) if v.kind == "output"]
    ins = [i + 1 for i, v in enumerate(vars_) if v.kind in ("x", "ref")]
    dep = f' dependencies="{" ".join(map(str, ins))}"' if ins else ' dependencies=""'
    out.append("    <Outputs>")
    out += [f'      <Unknown index="{i}"{dep}/>' for i in outs]
    out.append("    </Outputs>")
    out.append("    <InitialUnknowns>")
    out += [f'      <Unknown index="{i}"/>' for i in outs]
    out.append("    </InitialUnknowns>")
    out.append("  </ModelStructure>")
    out.append("</fmiModelDescription>")
    return "\n".join(out) + "\n"


def build_description(ident: str, sources: list[str]) -> str:
    """``sources/buildDescription.xml`` (the FMI 3.0 schema, which FMI 2.0.4 adopts)."""
    files = "\n".join(f'      <SourceFile name="{s}"/>' for s in sources)
    return ('<?xml version="1.0" encoding="UTF-8"?>\n<fmiBuildDescription fmiVersion="3.0">\n'
            f'  <BuildConfiguration modelIdentifier="{ident}" description="C99; compile with -ffp-contract=off '
            '(bit-identical to satexp) and link with -lm; the FMI 2.0 headers come from the importer">\n'
            '    <SourceFileSet language="C99" compilerOptions="-ffp-contract=off">\n'
            f"{files}\n"
            '      <IncludeDirectory name="."/>\n'
            "    </SourceFileSet>\n"
            '    <Library name="m"/>\n'
            "  </BuildConfiguration>\n</fmiBuildDescription>\n")


# ----------------------------------------------------------------- build
def platform_dir() -> str:
    """The FMI 2.0 binaries folder name of this machine (``linux64``, ``darwin64``, ``win64``)."""
    bits = "64" if platform.architecture()[0] == "64bit" else "32"
    sysname = {"Linux": "linux", "Darwin": "darwin", "Windows": "win"}.get(platform.system(), "linux")
    return sysname + bits


def build_fmu(experiment: str, case: str, part: str = "closed-loop", out: str | Path | None = None,
              seed: int | str | None = None, sets: list[str] | None = None,
              extra_cflags: list[str] | None = None) -> Path:
    """Build the FMU of one case.

    Parameters
    ----------
    experiment, case : str
    part : {"closed-loop", "controller"}
    out : path, optional
        The ``.fmu`` file; default ``<experiment>_<case>_<part>.fmu`` here.
    seed : int or "appendix", optional
        Seed of the first-layer draw, fixed in the FMU (default: the spec's).
    sets : list of str
        ``--set`` overrides, as for ``satexp run``.
    extra_cflags : list of str, optional
        More compiler flags (the tests add ``-Wall -Wextra -Wpedantic -Werror``).

    Returns
    -------
    Path
        The FMU written.

    Raises
    ------
    SatexpError
        Bad case or override, no compiler, no FMPy headers, a failed compile: one line.
    """
    if part not in PARTS:
        raise SatexpError(f"--part {part!r}: expected one of {', '.join(PARTS)}")
    c = case_inputs(experiment, case, seed, sets)
    vars_ = variables(c, part)
    ident = model_identifier(c, part)
    csrc = c_sources()
    hdr = fmi_headers()
    cc = compiler()
    core = sorted(csrc.glob("sx_*.c"))
    core_h = [csrc / "satexp.h"] + sorted(csrc.glob("sx_*.h"))
    # the GUID: a hash of everything the binary is built from but the GUID itself
    proto = model_source(c, part, vars_, "")
    h = hashlib.sha256(proto.encode())
    for f in [*core, *core_h, *(HERE / n for n in WRAPPER_FILES)]:
        h.update(f.read_bytes())
    guid = "{" + str(uuid.UUID(bytes=h.digest()[:16])) + "}"
    model_c = model_source(c, part, vars_, guid)
    sources = ["sx_fmi2.c", "sx_model.c"] + [f.name for f in core]
    out = Path(out) if out is not None else Path(f"{experiment}_{case}_{part}.fmu")
    with tempfile.TemporaryDirectory(prefix="satexp-fmu-") as tmp:
        t = Path(tmp)
        src = t / "sources"
        src.mkdir()
        for f in [*core, *core_h]:
            shutil.copy2(f, src / f.name)
        for n in WRAPPER_FILES:
            shutil.copy2(HERE / n, src / n)
        (src / "sx_model.c").write_text(model_c, encoding="utf-8")
        (src / "buildDescription.xml").write_text(build_description(ident, sources), encoding="utf-8")
        so = t / "binaries" / platform_dir() / f"{ident}.so"
        so.parent.mkdir(parents=True)
        argv = [*cc, *core_flags(), *(extra_cflags or []), "-fPIC", "-shared", "-fvisibility=default",
                "-I", str(src), "-I", str(hdr), *[str(src / s) for s in sources], "-o", str(so), "-lm"]
        r = subprocess.run(argv, capture_output=True, text=True, check=False)
        if r.returncode != 0:
            first = (r.stderr.strip().splitlines() or ["(no output)"])[0]
            raise SatexpError(f"satexp fmu: compiling {ident}.so failed: {first}")
        (t / "modelDescription.xml").write_text(
            model_description(c, part, vars_, guid, ident, sources), encoding="utf-8")
        res = t / "resources"
        res.mkdir()
        spec = dict(c.spec, fmu={"part": part, "case": case, "seed": c.seed, "guid": guid,
                                 "compiler": " ".join(cc), "cflags": core_flags() + list(extra_cflags or [])})
        (res / "spec.json").write_text(json.dumps(spec, indent=1, default=str) + "\n", encoding="utf-8")
        (res / "spec.toml").write_text(c.spec["meta"].get("source_toml", ""), encoding="utf-8")
        out.parent.mkdir(parents=True, exist_ok=True)
        part_file = out.with_name(out.name + ".part")
        with zipfile.ZipFile(part_file, "w", zipfile.ZIP_DEFLATED) as z:
            for f in sorted(t.rglob("*")):
                if f.is_file():
                    z.write(f, f.relative_to(t).as_posix())
        os.replace(part_file, out)
    return out
