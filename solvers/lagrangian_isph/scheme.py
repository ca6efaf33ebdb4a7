"""Lagrangian incompressible SPH for the Boussinesq cavity (projection after Cummins & Rudman 1999).

Particles move with the flow: Du/Dt = -grad p + Pr lap u + Ra Pr (T - 1/2) e_y, div u = 0,
DT/Dt = lap T (the seed's nondimensionalisation, eqs. (10)-(11) in Lagrangian form). Resolution
N: N x N particles, initially at the cell centres ((i + 1/2)/N), volume dx^2 each, at rest with
T = 1 - x (the seed's initial state).

One step, every operator from one pair list (particles and their mirror images across the four
walls, corners included, regenerated from the current positions):

1. viscous predictor  u_v = u^n + dt Pr lap u^n          (Cleary-Monaghan Laplacian, eq. 37)
2. PPE  lap p = div u_v / dt + div f,  f = Ra Pr (T^n - 1/2) e_y
   (divergence of the buoyancy with the temperature mirror: f is not a no-slip field; the
   ghost pressure is the shared buoyant rule p_g = p_s + f . (r_g - r_s), with f at the
   midpoint, so that hydrostatics is a discrete equilibrium)
3. correction  u^{n+1} = u_v + dt (f - grad p)           (difference-form gradient, eq. 32)
4. T by Heun's method with the same stencil (eqs. 68-69 without advection)
5. move  r^{n+1} = r^n + dt (u^n + u^{n+1}) / 2
6. Fickian shifting (:mod:`cavitybench.numerics.sph.shifting`) with a Taylor correction of u and T.

Option: a small density-invariance term in the PPE (Shao & Lo 2003, as a relaxation in the
manner of Asai et al. 2012), gamma (C0 - C_i) / (C0 dt^2) with C_i the kernel sum.

The PPE (step 2) and its reused preconditioner are in :mod:`.ppe`.

The wall heat flux is the discrete one: the heat the Laplacian exchanges between the particles
and the mirror images across the hot (cold) wall. Interior exchanges cancel pairwise, so the
energy balance closes exactly: at steady state hot and cold fluxes agree to the noise.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from cavitybench.numerics.march import velocity_scale
from cavitybench.numerics.sph import Box, QuinticSpline, make_ghosts
from cavitybench.numerics.sph.ghosts import BOTTOM, LEFT, RIGHT, TOP, periodic_ghosts
from cavitybench.numerics.sph.interpolation import moment_corrected
from cavitybench.numerics.sph.neighbours import cell_pair_list
from cavitybench.numerics.sph.operators import (apply_correction, cleary_monaghan_weights,
                                                gradient_correction, kernel_gradients, row_pointer)
from cavitybench.numerics.sph.pairsum import difference_sum, plain_sum
from cavitybench.numerics.sph.shifting import fickian_shift

from .ppe import PressureSolve


class ParticleEscape(RuntimeError):
    """A particle left the cavity."""


@dataclass
class Settings:
    h_ratio: float = 1.0
    eta: float = 1e-3
    kernel_gradient_correction: bool = True
    dt_safety: float = 1.0
    shifting: bool = True
    shift_coefficient: float = 6.0
    shift_cap: float = 0.1
    shift_floor: float = 0.3
    ppe_preconditioner: str = "auto"
    ppe_tol: float = 1e-8
    amg_reuse: int = 20
    lu_reuse: int = 10
    pressure_mirror: str = "buoyant_midpoint"
    diffusion_laplacian: str = "cleary_monaghan"
    wall_guard: str = "reflect"
    density_invariance: float = 0.0


@dataclass
class Timings:
    """Wall time per phase, summed over steps (seconds)."""

    neighbours: float = 0.0
    assembly: float = 0.0
    ppe: float = 0.0
    rest: float = 0.0
    steps: int = 0
    ppe_iterations: int = 0
    preconditioner_setups: int = 0

    def per_particle_step_us(self, n: int) -> dict:
        k = max(self.steps, 1) * n
        d = {p: 1e6 * getattr(self, p) / k for p in ("neighbours", "assembly", "ppe", "rest")}
        d["total"] = sum(d.values())
        return d


@dataclass
class Stencil:
    """Everything one step needs from the current positions."""

    ghosts: object
    indptr: np.ndarray
    j: np.ndarray
    gxV: np.ndarray  # V_j d/dx W_ij (corrected if asked): gradient and divergence
    gyV: np.ndarray
    gxV_plain: np.ndarray  # uncorrected: shifting
    gyV_plain: np.ndarray
    wL: np.ndarray  # Cleary-Monaghan weights of (f_j - f_i)
    wL_hot: np.ndarray  # the part across the hot / cold wall (discrete wall flux)
    wL_cold: np.ndarray
    column: np.ndarray  # unknown carried by each source
    vel_sign: np.ndarray
    tmap: object
    dy_ghost: np.ndarray
    r: np.ndarray = field(default=None)  # pair distances
    # sum_j w_ij r_ij per target (all pairs / hot-wall / cold-wall pairs): the first-moment
    # terms of the corrected Laplacian
    moments: dict = field(default=None)


class LagrangianISPH(PressureSolve):
    """State and time step of Lagrangian ISPH on N x N particles in the cavity."""

    def __init__(self, n: int, ra: float, pr: float, horizontal_walls: str = "adiabatic",
                 settings: Settings | None = None, aspect: float = 1.0,
                 wall_temperature=None, periodic: bool = False, lid_velocity: float = 0.0):
        self.s = s = settings or Settings()
        # test configuration: a periodic box instead of walls (Taylor-Green vortex; Ra = 0)
        self.periodic = bool(periodic)
        # test configuration: the top wall moves with u = lid_velocity (lid-driven cavity)
        self.lid_velocity = float(lid_velocity)
        if self.periodic and ra != 0:
            raise ValueError("the periodic box has no walls to carry buoyancy: Ra must be 0")
        self.N = n
        self.dx = 1.0 / n
        self.ny = max(2, int(round(n * aspect)))
        self.aspect = aspect
        self.ra, self.pr = float(ra), float(pr)
        xc = (np.arange(n) + 0.5) * self.dx
        yc = (np.arange(self.ny) + 0.5) * (aspect / self.ny)
        X, Y = np.meshgrid(xc, yc, indexing="ij")
        self.pos = np.column_stack([X.ravel(), Y.ravel()])
        self.n = self.pos.shape[0]
        self.volume = self.dx * (aspect / self.ny)
        self.kernel = QuinticSpline(s.h_ratio * self.dx)
        self.box = Box(0.0, 1.0, 0.0, aspect)
        self.buoyancy = self.ra * self.pr
        if wall_temperature is not None:
            # test-only configuration: T = wall_temperature(x, y) on every wall and inside
            self.tw = {w: wall_temperature for w in (LEFT, RIGHT, BOTTOM, TOP)}
            self.T = wall_temperature(self.pos[:, 0], self.pos[:, 1])
        else:
            conducting = lambda xx, yy: 1.0 - xx  # noqa: E731 - the linear conduction profile
            top_bottom = None if horizontal_walls == "adiabatic" else conducting
            self.tw = {LEFT: 1.0, RIGHT: 0.0, BOTTOM: top_bottom, TOP: top_bottom}
            self.T = 1.0 - self.pos[:, 0]
        self.u = np.zeros(self.n)
        self.v = np.zeros(self.n)
        self.p = np.zeros(self.n)
        self.t = 0.0
        self.timings = Timings()
        # the PPE preconditioner (an AMG hierarchy or LU factors of a recent matrix), its age
        # in steps and the CG iterations it took when fresh
        self._prec = None
        self._prec_age = 0
        self._prec_iterations = None
        # the matrix the preconditioner was built from and NumPy's global generator state
        # before (pyamg draws from it): what rebuilds the same preconditioner on a resume
        self._prec_matrix = None
        self._prec_rng = None
        self.wall_reflections = 0
        self.pin = 0  # the particle whose pressure is fixed at 0 (a fixed label: reproducible)
        # the kernel sum of the initial lattice (mirror images complete it: the same at every
        # particle), the reference of the density-invariance term
        self.C0 = float(np.mean(self.number_density(self.stencil(timed=False))))

    # ------------------------------------------------------------------ stencil
    def stencil(self, timed: bool = True) -> Stencil:
        """Mirror images, pairs and pair weights at the current positions."""
        timings = self.timings if timed else Timings()
        t0 = time.perf_counter()
        ghosts = self._ghosts()
        sources = np.vstack([self.pos, ghosts.positions])
        pairs = cell_pair_list(self.pos, sources, self.kernel.support)
        t1 = time.perf_counter()
        timings.neighbours += t1 - t0
        indptr = row_pointer(pairs)
        gx, gy = kernel_gradients(pairs, self.kernel)
        V = self.volume
        wL = cleary_monaghan_weights(pairs, gx, gy, V, self.s.eta * self.kernel.h)
        gxp, gyp = V * gx, V * gy
        if self.s.kernel_gradient_correction:
            Vj = np.full(pairs.j.size, V)
            cx, cy = apply_correction(pairs, gradient_correction(pairs, gx, gy, Vj, self.n),
                                      gx, gy)
            gxV, gyV = V * cx, V * cy
        else:
            gxV, gyV = gxp, gyp
        n = self.n
        walls = np.concatenate([np.zeros(n, int), ghosts.walls])[pairs.j]
        wL_hot = np.where((walls & LEFT) != 0, wL, 0.0)
        wL_cold = np.where((walls & RIGHT) != 0, wL, 0.0)
        column = np.concatenate([np.arange(n), ghosts.source])
        st = Stencil(ghosts, indptr, pairs.j, gxV, gyV, gxp, gyp, wL, wL_hot, wL_cold, column,
                     ghosts.velocity_signs(), ghosts.temperature_map(self.tw, self.box),
                     ghosts.positions[:, 1] - ghosts.positions_source[:, 1], pairs.r)
        if self.s.diffusion_laplacian == "corrected":
            st.moments = {"all": (plain_sum(indptr, wL * pairs.dx),
                                  plain_sum(indptr, wL * pairs.dy))}
        timings.assembly += time.perf_counter() - t1
        return st

    def _ghosts(self):
        if self.periodic:
            return periodic_ghosts(self.pos, self.box, self.kernel.support)
        return make_ghosts(self.pos, self.box, self.kernel.support)

    # ------------------------------------------------------------------ mirror values
    def _vel(self, st, f, component="v"):
        """Velocity with its mirror images: -u across a wall, +u across a corner; across a
        moving lid (test configuration) u_ghost = 2 U_lid - u (corner images of the lid
        take the mean of the two reflection orders, offset 0)."""
        g = st.vel_sign * f[st.ghosts.source]
        if component == "u" and self.lid_velocity:
            g = g + np.where(st.ghosts.walls == TOP, 2.0 * self.lid_velocity, 0.0)
        return np.concatenate([f, g])

    @staticmethod
    def _temp(st, T):
        return np.concatenate([T, st.tmap.S @ T + st.tmap.c])

    def _pressure_offset(self, st, T):
        """f . (r_g - r_s) with f at the midpoint (or the source, or 0 for Neumann)."""
        Ts = T[st.ghosts.source]
        if self.s.pressure_mirror == "neumann":
            return np.zeros(Ts.size)
        if self.s.pressure_mirror == "buoyant_midpoint":
            Tf = 0.5 * (Ts + st.tmap.S @ T + st.tmap.c)
        else:
            Tf = Ts
        return self.buoyancy * (Tf - 0.5) * st.dy_ghost

    # ------------------------------------------------------------------ time step
    def velocity_scale(self) -> float:
        """:func:`cavitybench.numerics.march.velocity_scale` of the run."""
        return velocity_scale(self.ra, self.pr)

    def time_step(self) -> tuple[float, str]:
        """dt = safety * min(0.25 h/U, 0.125 h^2/Pr, 0.125 h^2, 0.25 sqrt(h/|f|)).

        U is the current largest speed (at least 1e-3 of the a-priori scale), |f| the largest
        buoyancy Ra Pr max|T - 1/2|.
        """
        h = self.kernel.h
        U = max(float(np.max(np.hypot(self.u, self.v))), 1e-3 * self.velocity_scale())
        fmax = self.buoyancy * float(np.max(np.abs(self.T - 0.5)))
        limits = {"cfl": 0.25 * h / U, "viscous": 0.125 * h * h / self.pr,
                  "thermal": 0.125 * h * h,
                  "force": 0.25 * math.sqrt(h / fmax) if fmax > 0 else np.inf}
        key = min(limits, key=limits.get)
        return self.s.dt_safety * limits[key], key

    # ------------------------------------------------------------------ checkpoints
    def state(self) -> tuple[dict, dict]:
        """The particles and the preconditioner in use, as (arrays, JSON values)
        (:mod:`cavitybench.api.checkpoint`): :meth:`restore` on a model built with the same
        arguments continues with the steps this one would take."""
        arrays = {"pos": self.pos, "u": self.u, "v": self.v, "T": self.T, "p": self.p}
        meta = {"t": self.t, "wall_reflections": self.wall_reflections,
                "timings": dict(vars(self.timings)), "prec_age": self._prec_age,
                "prec_iterations": self._prec_iterations, "prec": None}
        if self._prec is not None and self._prec_matrix is not None:
            M = self._prec_matrix
            arrays.update(prec_data=M.data, prec_indices=M.indices, prec_indptr=M.indptr)
            kind, keys, pos, has_gauss, cached = self._prec_rng
            meta["prec"] = {"shape": list(M.shape),
                            "rng": [kind, keys.tolist(), int(pos), int(has_gauss),
                                    float(cached)]}
        return arrays, meta

    def restore(self, arrays: dict, meta: dict) -> None:
        """Take the state :meth:`state` returned. The preconditioner is rebuilt from its
        matrix with NumPy's global generator as it was at its first build; the caller sets the
        generator's state of the checkpoint afterwards."""
        import scipy.sparse as sp  # SciPy loads on first use (start-up: tests/test_startup.py)

        for name in ("pos", "u", "v", "T", "p"):
            setattr(self, name, np.array(arrays[name]))
        self.t = float(meta["t"])
        self.wall_reflections = int(meta["wall_reflections"])
        self.timings = Timings(**meta["timings"])
        self._prec_age, self._prec_iterations = meta["prec_age"], meta["prec_iterations"]
        self._prec = self._prec_matrix = self._prec_rng = None
        if meta["prec"] is not None:
            M = sp.csr_matrix((arrays["prec_data"], arrays["prec_indices"],
                               arrays["prec_indptr"]), shape=tuple(meta["prec"]["shape"]))
            kind, keys, pos, has_gauss, cached = meta["prec"]["rng"]
            self._prec_rng = (kind, np.asarray(keys, dtype=np.uint32), pos, has_gauss, cached)
            np.random.set_state(self._prec_rng)
            self._prec_matrix = M  # as assembled; the build gets a copy (pyamg sorts it)
            self._prec = self._build_preconditioner(M.copy(), self.preconditioner_kind())

    def diffusion(self, st, f_src, f, part="all"):
        """The Laplacian of the viscous and heat terms (``part``: all pairs, or only those
        across the hot or cold wall, the discrete wall flux).

        ``cleary_monaghan``: eq. (37), sum_j w_ij (f_j - f_i); conservative (pairwise
        antisymmetric exchanges) but inconsistent on disordered particles: it does not vanish
        for a linear field (error ~ 30 at 10 % lattice perturbation for grad f = (2, 3),
        measured). ``corrected``: eq. (37) applied to the Taylor remainder,
        sum_j w_ij (f_j - f_i - grad f_i . (r_j - r_i)) with the kernel-gradient-corrected
        grad f_i: exact for linear fields on any particle set (quadratic error ~8 % at 10 %
        perturbation), no longer exactly conservative.

        The wall flux (``part`` hot or cold) is in both cases the pairwise exchange of eq. (37)
        with the mirror images across that wall: on the initial lattice every stencil is
        symmetric and the two forms coincide; under disorder the corrected form no longer
        balances the wall fluxes exactly, and the hot-cold mismatch at steady state measures
        it (a correction term would cancel the flux of a linear profile altogether).
        """
        w = {"all": st.wL, "hot": st.wL_hot, "cold": st.wL_cold}[part]
        out = difference_sum(st.indptr, st.j, w, f_src, f)
        if st.moments is not None and part == "all":
            gx = difference_sum(st.indptr, st.j, st.gxV, f_src, f)
            gy = difference_sum(st.indptr, st.j, st.gyV, f_src, f)
            mx, my = st.moments[part]
            out += gx * mx + gy * my
        return out

    def step(self, dt: float) -> dict:
        """Advance one step of length dt. Returns the step's discrete wall fluxes."""
        st = self.stencil()
        t0 = time.perf_counter()
        u, v, T = self.u, self.v, self.T
        ind, j = st.indptr, st.j
        pr, B = self.pr, self.buoyancy
        lap = lambda f_src, f: self.diffusion(st, f_src, f)  # noqa: E731
        uv = u + dt * pr * lap(self._vel(st, u, "u"), u)
        vv = v + dt * pr * lap(self._vel(st, v), v)
        Tsrc = self._temp(st, T)
        div_v = difference_sum(ind, j, st.gxV, self._vel(st, uv, "u"), uv) + \
            difference_sum(ind, j, st.gyV, self._vel(st, vv), vv)
        div_f = B * difference_sum(ind, j, st.gyV, Tsrc, T)
        self.timings.rest += time.perf_counter() - t0
        rhs = div_v / dt + div_f
        if self.s.density_invariance > 0:
            # Shao & Lo (2003) density invariance, as a small relaxation of the divergence-
            # free PPE (Asai et al. 2012): lap p += gamma (C0 - C_i) / (C0 dt^2) pushes
            # particles out of crowded regions; gamma = 0 is the pure Cummins-Rudman PPE
            C = self.number_density(st)
            rhs = rhs + self.s.density_invariance * (self.C0 - C) / (self.C0 * dt * dt)
        p, off = self._solve_ppe(st, rhs, T)
        t1 = time.perf_counter()
        psrc = np.concatenate([p, p[st.ghosts.source] + off])
        gpx = difference_sum(ind, j, st.gxV, psrc, p)
        gpy = difference_sum(ind, j, st.gyV, psrc, p)
        u1 = uv - dt * gpx
        v1 = vv + dt * (B * (T - 0.5) - gpy)
        # Heun for T; the fluxes across the hot and cold walls of both stages
        V = self.volume
        R0 = lap(Tsrc, T)
        Tt = T + dt * R0
        Ttsrc = self._temp(st, Tt)
        R1 = lap(Ttsrc, Tt)
        T1 = T + 0.5 * dt * (R0 + R1)
        flux_hot = 0.5 * V * (self.diffusion(st, Tsrc, T, "hot").sum()
                              + self.diffusion(st, Ttsrc, Tt, "hot").sum())
        flux_cold = -0.5 * V * (self.diffusion(st, Tsrc, T, "cold").sum()
                                + self.diffusion(st, Ttsrc, Tt, "cold").sum())
        new_pos = self.pos + 0.5 * dt * np.column_stack([u + u1, v + v1])
        if self.s.shifting:
            speed = np.hypot(u1, v1)
            dr = fickian_shift(ind, st.gxV_plain, st.gyV_plain, speed, self.kernel.h, dt,
                               self.s.shift_coefficient,
                               self.s.shift_floor * self.velocity_scale(),
                               self.s.shift_cap * self.dx)
            # Taylor correction with the gradients of the new values on this step's stencil
            for name, f, src in (("u", u1, self._vel(st, u1, "u")), ("v", v1, self._vel(st, v1)),
                                 ("T", T1, self._temp(st, T1))):
                gx = difference_sum(ind, j, st.gxV, src, f)
                gy = difference_sum(ind, j, st.gyV, src, f)
                f += dr[:, 0] * gx + dr[:, 1] * gy
            new_pos += dr
        self.u, self.v, self.T, self.p, self.pos = u1, v1, T1, p, new_pos
        self.t += dt
        self.timings.rest += time.perf_counter() - t1
        self.timings.steps += 1
        self._check_inside()
        H = self.aspect
        return {"nu_hot": flux_hot / H, "nu_cold": flux_cold / H}

    #: Distance from a wall (in dx) below which ``wall_guard = "reflect"`` acts.
    GUARD = 1e-3

    def jitter(self, rng, amplitude: float) -> None:
        """Move every particle by a uniform draw from [-amplitude, amplitude] dx in each
        coordinate: a realisation of the start. The march is chaotic at convective Ra, so a
        start that differs by 1e-6 dx follows another realisation of the same statistics
        (LU and AMG pressure solves, whose answers differ by 1e-10, end 0.5 % apart in Nu
        at Ra = 1e5 on 20^2, within the batch-means uncertainty). Particles start dx/2
        from the walls, so they stay inside."""
        self.pos = self.pos + rng.uniform(-amplitude, amplitude, self.pos.shape) * self.dx

    def start_from(self, fields) -> None:
        """Take u, v and T at the particles from ``fields`` (a
        :class:`~cavitybench.api.fields.FieldSet` with u, v and T, sampled where the particles
        are) instead of the seed's initial state: a companion's start from the run it
        estimates. The pressure follows from the first step's projection."""
        x, y = self.pos[:, 0], self.pos[:, 1]
        for name in ("u", "v", "T"):
            setattr(self, name, np.array(fields.sample(name, x, y), dtype=float).ravel())

    def _check_inside(self):
        """Keep particles in the cavity, or report the first that left it.

        ``wall_guard = "reflect"``: a particle closer to a wall than 1e-3 dx (or past it) is
        reflected about that line and its normal velocity set to 0; every such event is
        counted (``wall_reflections``) and reported with the run. ``"none"``: a particle past
        a wall raises ParticleEscape (the run is reported as diverged).
        """
        if self.periodic:
            self.pos[:, 0] %= 1.0
            self.pos[:, 1] %= self.aspect
            return
        if self.s.wall_guard == "reflect":
            g = self.GUARD * self.dx
            for axis, lo, hi, vel in ((0, 0.0, 1.0, self.u), (1, 0.0, self.aspect, self.v)):
                c = self.pos[:, axis]
                low, high = c < lo + g, c > hi - g
                hit = low | high
                if np.any(hit):
                    c[low] = 2 * (lo + g) - c[low]
                    c[high] = 2 * (hi - g) - c[high]
                    vel[hit] = 0.0
                    self.wall_reflections += int(hit.sum())
        x, y = self.pos[:, 0], self.pos[:, 1]
        out = (x <= 0) | (x >= 1) | (y <= 0) | (y >= self.aspect)
        if np.any(out):
            k = int(np.flatnonzero(out)[0])
            raise ParticleEscape(f"{int(out.sum())} particle(s) left the cavity, e.g. particle "
                                 f"{k} at ({x[k]:.4g}, {y[k]:.4g}), t = {self.t:.6g}")

    # ------------------------------------------------------------------ diagnostics
    def diagnostics(self) -> dict:
        """Disorder, volume drift, kinetic energy and divergence at the current positions.

        ``nn_spread``: standard deviation of the nearest-neighbour distance / dx (0 on the
        initial lattice; mirror images count, so a particle close to a wall counts twice its
        wall distance); ``nn_min``: the smallest one / dx; ``volume_drift``: the SPH estimate
        of the occupied area, sum_i V / C_i with C_i = sum_j V W_ij (self and mirror images
        included), relative to the cavity area, minus 1; ``max_div``: max |div u|.
        """
        st = self.stencil(timed=False)
        rmin = _row_min(st.indptr, st.r) / self.dx
        V = self.volume
        C = self.number_density(st)
        u, v = self.u, self.v
        div = difference_sum(st.indptr, st.j, st.gxV, self._vel(st, u, "u"), u) + \
            difference_sum(st.indptr, st.j, st.gyV, self._vel(st, v), v)
        return {"nn_spread": float(np.std(rmin)), "nn_min": float(np.min(rmin)),
                "volume_drift": float(np.sum(V / C) / self.aspect - 1.0),
                "kinetic_energy": float(0.5 * V * np.sum(u**2 + v**2)),
                "max_div": float(np.max(np.abs(div)))}

    def number_density(self, st) -> np.ndarray:
        """C_i = sum_j V W_ij over the particle itself, its neighbours and mirror images
        (1 on the initial lattice to 6e-5): the SPH density relative to the fluid's."""
        V = self.volume
        self_term = V * float(self.kernel.value(0.0))
        return plain_sum(st.indptr, V * self.kernel.value(st.r)) + self_term

    def sample(self, points) -> dict:
        """Moment-corrected (linear MLS) u, v, T, p at ``points``: name -> (f, f_x, f_y)."""
        st = self.stencil(timed=False)  # the mirror images and their value rules
        ghosts = st.ghosts
        sources = np.vstack([self.pos, ghosts.positions])
        vals = {"u": self._vel(st, self.u, "u"), "v": self._vel(st, self.v),
                "T": self._temp(st, self.T),
                "p": np.concatenate([self.p, self.p[ghosts.source]
                                     + self._pressure_offset(st, self.T)])}
        vol = np.full(sources.shape[0], self.volume)
        return moment_corrected(np.asarray(points, float), sources, vol, self.kernel, vals)


def _row_min(indptr, r):
    out = np.full(indptr.size - 1, np.inf)
    counts = np.diff(indptr)
    has = counts > 0
    out[has] = np.minimum.reduceat(r, indptr[:-1][has])
    return out
