"""The DOLFINx side of the ``dolfinx`` adapter: a program run by an interpreter that imports
DOLFINx (Debian's ``python3-dolfinx-real`` lives under the system interpreter), not by
cavitybench's.

    python3 program.py INPUT.json OUTPUT.npz

It imports nothing of cavitybench (the interpreter has neither it nor its dependencies), only
DOLFINx, UFL, PETSc and NumPy. INPUT (written by :mod:`cavitybench_solvers.dolfinx`) holds
the mesh (points and triangles: the same mesh as the ``fem`` solver's), the scene's numbers
and the continuation schedule. The discretisation is the ``fem`` solver's (Taylor-Hood P2/P1
velocity-pressure, P2 temperature; buoyancy +Ra Pr (T - 1/2) e_y; u = 0 on the walls, T = 1
at x = 0, 0 at x = 1, T = 1 - x on conducting horizontal walls; the pressure pinned at
(0, 0)), solved by Newton's method with PETSc's LU through MUMPS (what a DOLFINx user runs),
along the continuation in Ra of :func:`cavitybench.numerics.newton.continuation` (the schedule comes
in INPUT; a stage that fails is retried half-way in log Ra from the last converged one). The
Newton test is :func:`cavitybench.numerics.newton.newton_solve`'s: update below tol max(|x|, 1) and
residual below tol max(r0, 1), max norms, with the step halved (to 1/16) until the residual
falls.

OUTPUT (npz): status, reason, Newton iterations and residual, stages, timings (import,
setup: mesh, spaces and form compilation, solve); u, v, T, p and psi on the P2 node grid
(x2, y2: the vertices and edge midpoints, a tensor grid on this mesh); the unreduced energy
residual at the wall temperature DOFs (the consistent wall flux) with their y; the integral
of u T - dT/dx.
"""

import json
import math
import sys
import time

T_START = time.perf_counter()

import numpy as np  # noqa: E402
import ufl  # noqa: E402
from dolfinx import fem, mesh  # noqa: E402
from dolfinx.fem.petsc import (  # noqa: E402
    apply_lifting,
    assemble_matrix,
    assemble_vector,
    create_matrix,
    create_vector,
    set_bc,
)
from mpi4py import MPI  # noqa: E402
from petsc4py import PETSc  # noqa: E402

IMPORT_S = time.perf_counter() - T_START


class NewtonFailure(Exception):
    pass


def build(spec):
    """Mesh, spaces, forms and boundary conditions."""
    comm = MPI.COMM_WORLD
    points = np.asarray(spec["points"], dtype=np.float64)
    cells = np.asarray(spec["triangles"], dtype=np.int64)
    domain = ufl.Mesh(ufl.VectorElement("Lagrange", ufl.triangle, 1))
    msh = mesh.create_mesh(comm, cells, points, domain)
    cell = msh.ufl_cell()
    element = ufl.MixedElement([ufl.VectorElement("Lagrange", cell, 2),
                                ufl.FiniteElement("Lagrange", cell, 1),
                                ufl.FiniteElement("Lagrange", cell, 2)])
    W = fem.FunctionSpace(msh, element)
    w = fem.Function(W)
    u, p, T = ufl.split(w)
    v, q, s = ufl.TestFunctions(W)
    ra = fem.Constant(msh, PETSc.ScalarType(spec["ra"]))
    pr = float(spec["pr"])
    dx = ufl.dx(metadata={"quadrature_degree": int(spec["quadrature_degree"])})
    energy = (ufl.dot(u, ufl.grad(T)) * s + ufl.inner(ufl.grad(T), ufl.grad(s))) * dx
    F = (ufl.inner(ufl.grad(u) * u, v) + pr * ufl.inner(ufl.grad(u), ufl.grad(v))
         - p * ufl.div(v) - ra * pr * (T - 0.5) * v[1] - q * ufl.div(u)) * dx + energy
    dw = ufl.TrialFunction(W)
    forms = {"F": fem.form(F), "J": fem.form(ufl.derivative(F, w, dw))}

    aspect = float(spec["aspect"])
    tol = 1e-12
    fdim = msh.topology.dim - 1
    V, _ = W.sub(0).collapse()
    Q, _ = W.sub(1).collapse()
    S, _ = W.sub(2).collapse()

    def facets(where):
        return mesh.locate_entities_boundary(msh, fdim, where)

    every = facets(lambda x: np.full(x.shape[1], True))
    hot = facets(lambda x: x[0] < tol)
    cold = facets(lambda x: x[0] > 1 - tol)
    horizontal = facets(lambda x: (x[1] < tol) | (x[1] > aspect - tol))
    zero_u = fem.Function(V)
    bcs = [fem.dirichletbc(zero_u, fem.locate_dofs_topological((W.sub(0), V), fdim, every),
                           W.sub(0))]
    T_wall = fem.Function(S)
    T_wall.interpolate(lambda x: 1.0 - x[0])
    T_facets = [hot, cold] + ([horizontal] if spec["horizontal_walls"] == "conducting" else [])
    for f in T_facets:
        bcs.append(fem.dirichletbc(T_wall, fem.locate_dofs_topological((W.sub(2), S), fdim, f),
                                   W.sub(2)))
    corner = fem.locate_dofs_geometrical(
        (W.sub(1), Q), lambda x: (np.abs(x[0]) < tol) & (np.abs(x[1]) < tol))
    bcs.append(fem.dirichletbc(fem.Function(Q), corner, W.sub(1)))
    walls = {name: fem.locate_dofs_topological((W.sub(2), S), fdim, f)
             for name, f in (("hot", hot), ("cold", cold))}
    return dict(msh=msh, W=W, w=w, ra=ra, forms=forms, bcs=bcs, V=V, Q=Q, S=S,
                walls=walls, T_wall=T_wall)


def conduction_state(m):
    w = m["w"]
    w.x.array[:] = 0.0
    T = w.sub(2)
    T.interpolate(lambda x: 1.0 - x[0])
    w.x.scatter_forward()


def newton(m, tol, max_iter, deadline):
    """Newton's method on the assembled system (module docstring); returns (iterations,
    residual)."""
    w, bcs, forms = m["w"], m["bcs"], m["forms"]
    A = m.setdefault("A", create_matrix(forms["J"]))
    b = m.setdefault("b", create_vector(forms["F"]))
    if "ksp" not in m:
        ksp = PETSc.KSP().create(MPI.COMM_WORLD)
        ksp.setType("preonly")
        pc = ksp.getPC()
        pc.setType("lu")
        pc.setFactorSolverType("mumps")
        m["ksp"] = ksp
    ksp = m["ksp"]
    dx = A.createVecRight()

    def residual():
        with b.localForm() as local:
            local.set(0.0)
        assemble_vector(b, forms["F"])
        apply_lifting(b, [forms["J"]], [bcs], x0=[w.vector], scale=-1.0)
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        set_bc(b, bcs, w.vector, -1.0)
        return b.norm(PETSc.NormType.NORM_INFINITY)

    set_bc(w.vector, bcs)  # the Dirichlet values first: the updates keep them
    r = residual()
    r0 = r
    for it in range(1, max_iter + 1):
        if deadline is not None and time.perf_counter() > deadline:
            raise TimeoutError("time budget")
        A.zeroEntries()
        assemble_matrix(A, forms["J"], bcs=bcs)
        A.assemble()
        ksp.setOperators(A)
        ksp.solve(b, dx)
        x_old = w.x.array.copy()
        step = dx.norm(PETSc.NormType.NORM_INFINITY)
        lam, r_new = 1.0, math.inf
        while lam >= 1.0 / 16:
            w.x.array[:] = x_old - lam * dx.array_r
            w.x.scatter_forward()
            r_new = residual()
            if np.isfinite(r_new) and r_new < r or lam <= 1.0 / 16:
                break
            lam /= 2
        if not np.isfinite(r_new):
            raise NewtonFailure("non-finite residual")
        r = r_new
        if lam * step <= tol * max(float(np.max(np.abs(w.x.array))), 1.0) and \
                r <= tol * max(r0, 1.0):
            return it, r
    raise NewtonFailure(f"Newton did not converge in {max_iter} iterations (residual {r:.3g})")


def continuation(m, spec, deadline):
    schedule = list(spec["schedule"])
    target = float(spec["ra"])
    stages, iterations, prev, saved = [], 0, None, None
    first_floor, min_ratio = 1e3, 1.02
    residual = None
    while schedule:
        r = schedule[0]
        m["ra"].value = r
        if saved is None:
            conduction_state(m)
        else:
            m["w"].x.array[:] = saved
        tol = spec["newton_tol"] if r == target else max(spec["stage_tol"], spec["newton_tol"])
        try:
            its, residual = newton(m, tol, spec["max_newton"], deadline)
            iterations += its
        except NewtonFailure as exc:
            if prev is None:
                if r / first_floor >= min_ratio:
                    schedule.insert(0, math.sqrt(r * first_floor))
                    continue
                raise NewtonFailure(f"{exc} at Ra = {r:.4g}") from None
            mid = math.sqrt(r * prev)
            if mid / prev < min_ratio:
                raise NewtonFailure(f"continuation stall at Ra = {prev:.4g}: {exc}") from None
            schedule.insert(0, mid)
            continue
        saved, prev = m["w"].x.array.copy(), r
        stages.append(r)
        schedule.pop(0)
    return stages, iterations, residual


def outputs(m, spec):
    """Fields on the P2 node grid, the wall residuals and the heat-flux integral."""
    w, S, V = m["w"], m["S"], m["V"]
    uh, ph, Th = w.sub(0).collapse(), w.sub(1).collapse(), w.sub(2).collapse()
    xyS = S.tabulate_dof_coordinates()[:, :2]

    def axis(values):  # the distinct coordinates (the mesh's are at least 1e-9 apart)
        v = np.sort(values)
        return v[np.concatenate([[True], np.diff(v) > 1e-9])]

    x2, y2 = axis(xyS[:, 0]), axis(xyS[:, 1])

    def grid_of(xy, values):
        i = np.searchsorted(0.5 * (x2[1:] + x2[:-1]), xy[:, 0])
        j = np.searchsorted(0.5 * (y2[1:] + y2[:-1]), xy[:, 1])
        out = np.full((x2.size, y2.size), np.nan)
        out[i, j] = values
        if np.isnan(out).any():
            raise RuntimeError("the P2 nodes are not a tensor grid")
        return out

    xyV = V.tabulate_dof_coordinates()[:, :2]
    uv = uh.x.array.reshape(-1, 2)
    p2 = fem.Function(S)
    p2.interpolate(ph)  # P1 in P2: exact
    # psi: -lap psi = omega = dv/dx - du/dy, psi = 0 on the walls (P2)
    psi_t, phi = ufl.TrialFunction(S), ufl.TestFunction(S)
    uu = ufl.split(w)[0]
    omega = uu[1].dx(0) - uu[0].dx(1)
    msh = m["msh"]
    fdim = msh.topology.dim - 1
    every = mesh.locate_entities_boundary(msh, fdim, lambda x: np.full(x.shape[1], True))
    bc = fem.dirichletbc(PETSc.ScalarType(0.0), fem.locate_dofs_topological(S, fdim, every), S)
    problem = fem.petsc.LinearProblem(
        ufl.inner(ufl.grad(psi_t), ufl.grad(phi)) * ufl.dx, omega * phi * ufl.dx, bcs=[bc],
        petsc_options={"ksp_type": "preonly", "pc_type": "lu",
                       "pc_factor_mat_solver_type": "mumps"})
    psi = problem.solve()
    # the unreduced energy residual (no Dirichlet rows): its wall sums are the wall fluxes
    raw = create_vector(m["forms"]["F"])
    with raw.localForm() as local:
        local.set(0.0)
    assemble_vector(raw, m["forms"]["F"])
    raw.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    R = raw.array_r
    wall = {}
    for name, (dofs_w, dofs_s) in m["walls"].items():
        wall[f"wall_y_{name}"] = xyS[dofs_s, 1]
        wall[f"wall_r_{name}"] = R[dofs_w]
    uT = ufl.split(w)
    qx = fem.assemble_scalar(fem.form((uT[0][0] * uT[2] - uT[2].dx(0)) * ufl.dx))
    return {"x2": x2, "y2": y2, "u": grid_of(xyV, uv[:, 0]), "v": grid_of(xyV, uv[:, 1]),
            "T": grid_of(xyS, Th.x.array), "p": grid_of(xyS, p2.x.array),
            "psi": grid_of(xyS, psi.x.array), "qx_integral": float(qx),
            "unknowns_T": int(xyS.shape[0]),
            "dofs": int(m["W"].dofmap.index_map.size_global * m["W"].dofmap.index_map_bs),
            **wall}


def main(argv):
    with open(argv[1]) as fh:
        spec = json.load(fh)
    budget = spec.get("time_budget_s")
    t0 = time.perf_counter()
    m = build(spec)
    # the forms are compiled (FFCx, cached on disk) in build(): setup time, which the time
    # budget allows for (it counts from here)
    setup = time.perf_counter() - t0
    deadline = None if budget is None else time.perf_counter() + float(budget)
    t1 = time.perf_counter()
    out = {"import_s": IMPORT_S, "setup_s": setup}
    try:
        stages, its, residual = continuation(m, spec, deadline)
    except NewtonFailure as exc:
        out.update(status="diverged", reason=str(exc), solve_s=time.perf_counter() - t1)
        np.savez(argv[2], **out)
        return
    except TimeoutError:
        out.update(status="timeout", reason=f"time budget {budget:g} s",
                   solve_s=time.perf_counter() - t1)
        np.savez(argv[2], **out)
        return
    out.update(status="converged", reason="Newton converged", steps=its, residual=residual,
               stages=np.asarray(stages), solve_s=time.perf_counter() - t1)
    t2 = time.perf_counter()
    out.update(outputs(m, spec))
    out["post_s"] = time.perf_counter() - t2
    np.savez(argv[2], **out)


if __name__ == "__main__":
    main(sys.argv)
