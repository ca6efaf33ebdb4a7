"""An OpenFOAM case from a scene, and its results read back.

The scene's equations in de Vahl Davis's scaling (length L, velocity alpha / L),

    u . grad u = -grad p + Pr lap u + Ra Pr (T - 1/2) e_y,     u . grad T = lap T,

are OpenFOAM's Boussinesq equations (``buoyantBoussinesqSimpleFoam`` and ``...PimpleFoam``)
with nu = Pr, Pr = Pr (so the thermal diffusivity nu / Pr = 1), beta = 1, TRef = 1/2 and
g = (0, -Ra Pr, 0): OpenFOAM's buoyancy rho_k g with rho_k = 1 - beta (T - TRef) is then the
hydrostatic part (in p_rgh) plus +Ra Pr (T - 1/2) e_y. The mesh is one ``blockMesh`` block,
one cell thick (front and back ``empty``), ``resolution`` cells per side (times the aspect
ratio in y), graded towards every wall: each half of a side has half the cells, growing from
the wall to the middle by the ratio ``grading`` (largest over smallest cell; 1 is uniform).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

HEADER = """FoamFile
{{
    version     2.0;
    format      ascii;
    class       {cls};
    object      {name};
}}
"""

#: Convection schemes offered (OpenFOAM names); all second order but upwind.
CONVECTION = {"linear": "Gauss linear", "linearUpwind": "Gauss linearUpwind grad({f})",
              "limitedLinear": "Gauss limitedLinear 1", "upwind": "Gauss upwind"}


def _write(path: Path, name: str, body: str, cls: str = "dictionary") -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(HEADER.format(cls=cls, name=name) + body)


def _grading(g: float) -> str:
    """blockMesh multi-grading of one direction: half the length and half the cells from
    each wall, cells growing by ``g`` towards the middle."""
    if g == 1.0:
        return "1"
    return f"((0.5 0.5 {g:.12g}) (0.5 0.5 {1.0 / g:.12g}))"


def write_case(root: Path, scene, n: int, options: dict, transient: bool) -> dict:
    """Write the case for ``scene`` at ``n`` cells per side into ``root``; returns what the
    reader needs (cells in x and y)."""
    nx, ny = n, max(1, int(round(n * scene.aspect)))
    H = scene.aspect
    dz = 1.0 / n
    g = options["grading"]
    _write(root / "system/blockMeshDict", "blockMeshDict", f"""
convertToMeters 1;
vertices ((0 0 0) (1 0 0) (1 {H!r} 0) (0 {H!r} 0) (0 0 {dz!r}) (1 0 {dz!r}) (1 {H!r} {dz!r})
          (0 {H!r} {dz!r}));
blocks (hex (0 1 2 3 4 5 6 7) ({nx} {ny} 1) simpleGrading ({_grading(g)} {_grading(g)} 1));
edges ();
boundary
(
    hot {{ type wall; faces ((0 4 7 3)); }}
    cold {{ type wall; faces ((1 2 6 5)); }}
    bottom {{ type wall; faces ((0 1 5 4)); }}
    top {{ type wall; faces ((3 7 6 2)); }}
    frontAndBack {{ type empty; faces ((0 3 2 1) (4 5 6 7)); }}
);
""")
    ra_pr = scene.ra * scene.pr
    _write(root / "constant/transportProperties", "transportProperties", f"""
transportModel Newtonian;
nu      {scene.pr!r};
beta    1;
TRef    0.5;
Pr      {scene.pr!r};
Prt     0.85;
""")
    _write(root / "constant/g", "g", f"""
dimensions [0 1 -2 0 0 0 0];
value (0 {-ra_pr!r} 0);
""", cls="uniformDimensionedVectorField")
    _write(root / "constant/turbulenceProperties", "turbulenceProperties",
           "\nsimulationType laminar;\n")
    if transient:
        end, dt = scene.t_end, options["dt"]
        control = f"""
application buoyantBoussinesqPimpleFoam;
startFrom startTime; startTime 0; stopAt endTime; endTime {end!r}; deltaT {dt!r};
writeControl adjustableRunTime; writeInterval {scene.history_interval!r};
adjustTimeStep no;
"""
    else:
        control = f"""
application buoyantBoussinesqSimpleFoam;
startFrom startTime; startTime 0; stopAt endTime; endTime {options['max_iterations']};
deltaT 1; writeControl timeStep; writeInterval {options['max_iterations']};
"""
    _write(root / "system/controlDict", "controlDict", control + """
purgeWrite 0; writeFormat ascii; writePrecision 14; writeCompression off;
timeFormat general; timePrecision 10; runTimeModifiable false;
""")
    conv = CONVECTION[options["convection"]]
    _write(root / "system/fvSchemes", "fvSchemes", f"""
ddtSchemes {{ default {'backward' if transient else 'steadyState'}; }}
gradSchemes {{ default Gauss linear; }}
divSchemes
{{
    default none;
    div(phi,U) {'' if transient else 'bounded '}{conv.format(f='U')};
    div(phi,T) {'' if transient else 'bounded '}{conv.format(f='T')};
    div((nuEff*dev2(T(grad(U))))) Gauss linear;
}}
laplacianSchemes {{ default Gauss linear corrected; }}
interpolationSchemes {{ default linear; }}
snGradSchemes {{ default corrected; }}
""")
    tol = options["residual_tol"]
    if transient:
        algorithm = """
PIMPLE { momentumPredictor yes; nOuterCorrectors 1; nCorrectors 2;
         nNonOrthogonalCorrectors 0; pRefCell 0; pRefValue 0; }
"""
        final = """
    "(U|T)Final" { solver PBiCGStab; preconditioner DILU; tolerance 1e-10; relTol 0; }
    p_rghFinal { solver GAMG; smoother DIC; tolerance 1e-10; relTol 0; }
"""
    else:
        algorithm = f"""
SIMPLE
{{
    momentumPredictor yes; nNonOrthogonalCorrectors 0; pRefCell 0; pRefValue 0;
    residualControl {{ p_rgh {tol!r}; U {tol!r}; T {tol!r}; }}
}}
relaxationFactors
{{
    fields {{ p_rgh {options['relax_p']!r}; }}
    equations {{ U {options['relax_u']!r}; T {options['relax_t']!r}; }}
}}
"""
        final = ""
    _write(root / "system/fvSolution", "fvSolution", f"""
solvers
{{
    p_rgh {{ solver GAMG; smoother DIC; tolerance 1e-10; relTol 0.01; }}
    "(U|T)" {{ solver PBiCGStab; preconditioner DILU; tolerance 1e-12; relTol 0.1; }}
{final}}}
{algorithm}""")
    x_centres = None
    if scene.horizontal_walls == "conducting":
        x_faces = face_coordinates(nx, g)
        x_centres = 0.5 * (x_faces[1:] + x_faces[:-1])
    _write_fields(root / "0", scene, x_centres)
    return {"nx": nx, "ny": ny}


def face_coordinates(n: int, g: float, length: float = 1.0) -> np.ndarray:
    """The cell faces blockMesh makes for :func:`_grading`: in each half, n/2 cells (blockMesh
    rounds an odd count) whose widths grow geometrically by g^(1/(m - 1)) from the wall."""
    halves = [n // 2 + n % 2, n // 2] if n > 1 else [1, 0]
    widths = []
    for k, m in enumerate(halves):
        if m == 0:
            continue
        r = g ** (1.0 / (m - 1)) if m > 1 and g != 1.0 else 1.0
        w = r ** np.arange(m)
        w = 0.5 * length * w / w.sum()
        widths.append(w if k == 0 else w[::-1])
    faces = np.concatenate([[0.0], np.cumsum(np.concatenate(widths))])
    return faces * length / faces[-1]


def _write_fields(zero: Path, scene, x_centres) -> None:
    walls = ("hot", "cold", "bottom", "top")
    empty = "    frontAndBack { type empty; }\n"

    def field(name, cls, dims, internal, patches):
        body = f"\ndimensions {dims};\ninternalField {internal};\nboundaryField\n{{\n"
        for patch in walls:
            body += f"    {patch} {{ {patches[patch]} }}\n"
        _write(zero / name, name, body + empty + "}\n", cls=cls)

    field("U", "volVectorField", "[0 1 -1 0 0 0 0]", "uniform (0 0 0)",
          {p: "type noSlip;" for p in walls})
    field("p_rgh", "volScalarField", "[0 2 -2 0 0 0 0]", "uniform 0",
          {p: "type fixedFluxPressure; rho rhok; value uniform 0;" for p in walls})
    field("p", "volScalarField", "[0 2 -2 0 0 0 0]", "uniform 0",
          {p: "type calculated; value uniform 0;" for p in walls})
    field("alphat", "volScalarField", "[0 2 -1 0 0 0 0]", "uniform 0",
          {p: "type calculated; value uniform 0;" for p in walls})
    if x_centres is None:
        horizontal = "type zeroGradient;"
    else:
        values = " ".join(f"{1.0 - float(x):.17g}" for x in x_centres)
        horizontal = (f"type fixedValue; value nonuniform List<scalar> {x_centres.size} "
                      f"({values});")
    field("T", "volScalarField", "[0 0 0 1 0 0 0]", "uniform 0.5",
          {"hot": "type fixedValue; value uniform 1;",
           "cold": "type fixedValue; value uniform 0;",
           "bottom": horizontal, "top": horizontal})


# ---------------------------------------------------------------------- reading results
_LIST = re.compile(r"internalField\s+nonuniform\s+List<(scalar|vector)>\s*(\d+)\s*\(",
                   re.S)


def read_internal(path: Path) -> np.ndarray:
    """The internal field of an ASCII OpenFOAM field file: (N,) scalars or (N, 3) vectors
    (a ``uniform`` value is returned as one row)."""
    text = path.read_text()
    m = _LIST.search(text)
    if m is None:
        u = re.search(r"internalField\s+uniform\s+\(?([^;)]*)\)?;", text)
        if u is None:
            raise ValueError(f"{path.name}: no internalField")
        return np.array([float(v) for v in u.group(1).split()])[None]
    kind, count = m.group(1), int(m.group(2))
    body = text[m.end():]
    width = 3 if kind == "vector" else 1
    values = np.array(body.replace("(", " ").replace(")", " ").split()[:count * width],
                      dtype=float)
    if values.size != count * width:
        raise ValueError(f"{path.name}: {values.size} numbers for {count} {kind}s")
    return values.reshape(count, 3) if width == 3 else values


def read_points(path: Path) -> np.ndarray:
    """constant/polyMesh/points (ASCII) as (N, 3)."""
    text = path.read_text()
    m = re.search(r"\n(\d+)\s*\(", text)
    count = int(m.group(1))
    values = np.array(text[m.end():].replace("(", " ").replace(")", " ").split()[:3 * count],
                      dtype=float)
    return values.reshape(count, 3)


def time_directories(root: Path) -> list[tuple[float, Path]]:
    """The written time directories after 0, in time order."""
    out = []
    for p in root.iterdir():
        try:
            t = float(p.name)
        except ValueError:
            continue
        if p.is_dir() and t > 0:
            out.append((t, p))
    return sorted(out)
