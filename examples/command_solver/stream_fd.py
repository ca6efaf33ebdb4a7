"""A separate program that speaks cavitybench's command protocol: stream function and
vorticity by second-order finite differences on a uniform grid, dense Newton, plain NumPy.

    python stream_fd.py INPUT.json OUTPUT.npz

It reads the scene from INPUT (protocol 1, :mod:`cavitybench.plugins.command`), solves the steady
Boussinesq equations in de Vahl Davis's scaling,

    lap psi = -omega,
    u . grad omega = Pr lap omega + Ra Pr dT/dx,
    u . grad T = lap T,           u = d psi / dy, v = -d psi / dx,

on n x n nodes (walls included; resolution n), with psi = 0 on the walls, the wall vorticity
from Woods's second-order formula omega_w = -(8 psi_1 - psi_2) / (2 h^2), T = 1 at x = 0 and
0 at x = 1, and dT/dy = 0 (one-sided, second order) or T = 1 - x on the horizontal walls;
continuation in Ra by factors of 10 from 1e3. It writes x, y, u, v, T, psi and the status; the
harness takes the wall heat flux from T. Dense linear algebra: a sketch of an external code for
the protocol's tests and example, meant for n <= 41, not a solver to benchmark.
"""

import json
import sys
import time

import numpy as np


def operators(n, h):
    """Second-order central first and second differences on n nodes (rows at the ends are
    one-sided; they are replaced by boundary rows where used)."""
    D1 = np.zeros((n, n))
    D2 = np.zeros((n, n))
    for i in range(1, n - 1):
        D1[i, i - 1], D1[i, i + 1] = -0.5 / h, 0.5 / h
        D2[i, i - 1], D2[i, i], D2[i, i + 1] = 1 / h**2, -2 / h**2, 1 / h**2
    return D1, D2


def solve(scene, n, tol, max_newton):
    h = 1.0 / (n - 1)
    x = np.linspace(0.0, 1.0, n)
    D1, D2 = operators(n, h)
    eye = np.eye(n)
    # unknowns ordered [i, j] -> i * n + j (x index first)
    Dx, Dy = np.kron(D1, eye), np.kron(eye, D1)
    L = np.kron(D2, eye) + np.kron(eye, D2)
    N = n * n
    idx = np.arange(N).reshape(n, n)
    wall = np.zeros((n, n), bool)
    wall[0, :] = wall[-1, :] = wall[:, 0] = wall[:, -1] = True
    interior = ~wall.ravel()
    X = np.repeat(x, n).reshape(n, n)
    conducting = scene["horizontal_walls"] == "conducting"
    pr, ra_target = scene["pr"], scene["ra"]

    # boundary rows (linear): psi = 0; Woods's wall vorticity; T conditions
    B_psi_om = np.zeros((N, 2 * N))  # rows of omega's boundary conditions on (psi, omega)
    walls = [(idx[0, 1:-1], idx[1, 1:-1], idx[2, 1:-1]), (idx[-1, 1:-1], idx[-2, 1:-1],
             idx[-3, 1:-1]), (idx[1:-1, 0], idx[1:-1, 1], idx[1:-1, 2]),
             (idx[1:-1, -1], idx[1:-1, -2], idx[1:-1, -3])]
    for w, first, second in walls:
        B_psi_om[w, N + w] = 1.0
        B_psi_om[w, first] = 8 / (2 * h**2)
        B_psi_om[w, second] = -1 / (2 * h**2)
    for c in (idx[0, 0], idx[0, -1], idx[-1, 0], idx[-1, -1]):
        B_psi_om[c, N + c] = 1.0  # corners: omega = 0 (no interior stencil reaches them)
    T_rows = np.zeros((N, N))
    T_rhs = np.zeros(N)
    T_rows[idx[0, :], idx[0, :]] = 1.0
    T_rhs[idx[0, :]] = 1.0
    T_rows[idx[-1, :], idx[-1, :]] = 1.0
    for j0, j1, j2 in ((0, 1, 2), (-1, -2, -3)):
        rows = idx[1:-1, j0]
        if conducting:
            T_rows[rows, rows] = 1.0
            T_rhs[rows] = 1.0 - x[1:-1]
        else:
            T_rows[rows, rows] = -3.0
            T_rows[rows, idx[1:-1, j1]] = 4.0
            T_rows[rows, idx[1:-1, j2]] = -1.0

    def residual_and_jacobian(z, ra):
        psi, om, T = z[:N], z[N:2 * N], z[2 * N:]
        u, v = Dy @ psi, -(Dx @ psi)
        R = np.empty(3 * N)
        J = np.zeros((3 * N, 3 * N))
        # psi: lap psi + omega = 0 inside, psi = 0 on the walls
        R[:N] = np.where(interior, L @ psi + om, psi)
        J[:N, :N] = np.where(interior[:, None], L, np.eye(N))
        J[:N, N:2 * N] = np.where(interior[:, None], np.eye(N), 0.0)
        # omega
        adv_om = u * (Dx @ om) + v * (Dy @ om)
        r_om = adv_om - pr * (L @ om) - ra * pr * (Dx @ T)
        r_om_wall = B_psi_om @ z[:2 * N]
        R[N:2 * N] = np.where(interior, r_om, r_om_wall)
        Jom_psi = (Dx @ om)[:, None] * Dy - (Dy @ om)[:, None] * Dx
        Jom_om = u[:, None] * Dx + v[:, None] * Dy - pr * L
        J[N:2 * N, :N] = np.where(interior[:, None], Jom_psi, B_psi_om[:, :N])
        J[N:2 * N, N:2 * N] = np.where(interior[:, None], Jom_om, B_psi_om[:, N:])
        J[N:2 * N, 2 * N:] = np.where(interior[:, None], -ra * pr * Dx, 0.0)
        # T
        on_T_wall = T_rows.any(axis=1)
        r_T = u * (Dx @ T) + v * (Dy @ T) - L @ T
        R[2 * N:] = np.where(on_T_wall, T_rows @ T - T_rhs, r_T)
        JT_psi = (Dx @ T)[:, None] * Dy - (Dy @ T)[:, None] * Dx
        JT_T = u[:, None] * Dx + v[:, None] * Dy - L
        J[2 * N:, :N] = np.where(on_T_wall[:, None], 0.0, JT_psi)
        J[2 * N:, 2 * N:] = np.where(on_T_wall[:, None], T_rows, JT_T)
        return R, J

    z = np.concatenate([np.zeros(2 * N), (1.0 - X).ravel()])
    stages = [ra for ra in (1e3 * 10**k for k in range(8)) if ra < ra_target] + [ra_target]
    steps = 0
    for ra in stages:
        for it in range(max_newton):
            R, J = residual_and_jacobian(z, ra)
            res = float(np.linalg.norm(R, np.inf))
            if not np.isfinite(res):
                return None, "diverged", f"non-finite residual at Ra = {ra:g}", steps, res
            if res < tol * max(1.0, ra * pr):
                break
            z -= np.linalg.solve(J, R)
            steps += 1
        else:
            return None, "max_steps", f"Newton did not converge at Ra = {ra:g}", steps, res
    psi, T = z[:N], z[2 * N:]
    u, v = (Dy @ psi).reshape(n, n), -(Dx @ psi).reshape(n, n)
    u[wall], v[wall] = 0.0, 0.0
    fields = {"x": x, "y": x.copy(), "u": u, "v": v, "T": T.reshape(n, n),
              "psi": psi.reshape(n, n)}
    return fields, "converged", f"Newton converged (stages {len(stages)})", steps, res


def main(argv):
    t0 = time.perf_counter()
    with open(argv[1]) as fh:
        spec = json.load(fh)
    if spec.get("protocol") != 1:
        raise SystemExit(f"protocol {spec.get('protocol')} not supported")
    scene, n, opts = spec["scene"], int(spec["resolution"]), spec["options"]
    fields, status, reason, steps, res = solve(scene, n, opts["tol"], opts["max_newton"])
    out = {"status": status, "reason": reason, "steps": steps, "residual": res,
           "residual_kind": "newton", "setup_s": 0.0, "solve_s": time.perf_counter() - t0}
    out.update(fields or {})
    np.savez(argv[2], **out)


if __name__ == "__main__":
    main(sys.argv)
