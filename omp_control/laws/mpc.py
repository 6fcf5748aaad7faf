"""
``mpc``: linear MPC on the model linearised along the reference, solved with OSQP.

Along the reference x_r(t), carried ahead by its first two derivatives, the feed-forward
voltages u_r = B(theta_r)^-1 (x_r'' - A x_r') drive the model (eq 9) exactly on it. About
them, with e_p = x1 - x_r, e_v = x2 - x_r' and du = u - u_r,

    e_v' = A e_v + B(theta_r) du + g e_theta,    g = (-a_y, a_x, 0),    a = x_r'' - A x_r'

(g: the turn of B(theta) u_r = a with the heading). Held over each step of ``mpc.dt`` (the
voltages are held over the period, eq 20's zero-order hold) the state z = (e_p, e_v) moves by

    e_p+ = e_p + dt e_v + dt^2 / 2 (B du + g e_theta),
    e_v+ = e_v + dt (A e_v + B du + g e_theta).

Each period the QP

    min  sum_k (e_p,k^T Q e_p,k + e_v,k^T Q_v e_v,k + du_k^T R du_k),   k = 1..N  (du: 0..N-1)
    s.t. the steps above from the measured z_0,   -u_max <= u_r,k + du_k <= u_max

is solved by OSQP (Stellato et al., OSQP: an operator splitting solver for quadratic programs,
Math. Prog. Comp. 2020), in the sparse form of its MPC example: the states and voltages of the
whole horizon are the unknowns, the steps equality rows. Only the matrix's values change from
period to period (the reference turns B), so the solver is set up once and updated, and
warm-started from the last plan shifted by a step. The first voltages are sent. e_b = e_v;
alpha = the velocity the plan reaches at the end of the first step.

OSQP and SciPy (the extra [studies]) are imported when the law is built, not with this module,
whose parameters are known without them; a law built without them is refused (MissingExtra).

The solver runs a fixed number of iterations between adaptations of its step (never by the
clock), so that a run is repeatable to the last bit.
"""

from __future__ import annotations

import numpy as np
from omp_control.controller import ControlStep
from omp_control.laws.common import diagonal, errors, result
from omp_control.model import B_inv, B_matrix, PlatformParams
from omp_control.parameters import own_spec
from omp_control.registry import LAW, MissingExtra

WEIGHT_LIMIT = 1e12  # the largest weight of the cost
PARAMETERS = (
    own_spec('mpc', 'horizon', 'integer', '1', 'steps of mpc.dt in the horizon', 'mpc_horizon',
             low=1, high=200, default=10),
    own_spec('mpc', 'dt', 'double', 's', 'step of the horizon (10 x 75 ms: 0.75 s ahead)',
             'mpc_dt', high=10.0, positive=True, default=0.075),
    own_spec('mpc', 'q', 'double_array', '1/m^2, 1/m^2, 1/rad^2', 'weight of e_p in the cost, '
             'diagonal (1 mm costs 1, 1 deg 9)', 'mpc_q', low=0.0, high=WEIGHT_LIMIT,
             default=(1e6, 1e6, 3e4)),
    own_spec('mpc', 'qv', 'double_array', 's^2/m^2, s^2/m^2, s^2/rad^2', 'weight of the '
             'velocity error in the cost, diagonal (1 cm/s costs 1)', 'mpc_qv', low=0.0,
             high=WEIGHT_LIMIT, default=(1e4, 1e4, 1e3)),
    own_spec('mpc', 'r', 'double_array', '1/V^2', 'weight of the voltages off the feed-forward, '
             'diagonal (1 V costs 1)', 'mpc_r', low=0.0, high=WEIGHT_LIMIT,
             default=(1.0, 1.0, 1.0)),
    own_spec('mpc', 'max_iter', 'integer', '1', "the solver's iterations a period, at most",
             'mpc_max_iter', low=1, high=100000, default=200),
)
#: the gains a tuning may change (omp_studies.tuning)
TUNABLE = ('controller.mpc.q', 'controller.mpc.qv')

SETTINGS = {
    'eps_abs': 1e-6, 'eps_rel': 1e-6,  # [1] the QP's tolerances: well below a millimetre's cost
    'adaptive_rho_interval': 25,  # [iterations] fixed, so that the solution is repeatable
    'check_termination': 5,  # [iterations] between the checks of convergence
    'polishing': False, 'verbose': False, 'warm_starting': True}


class MPC:
    """Linear MPC over N steps of dt [s], weights Q, Q_v, R, voltages within u_max [V]."""

    def __init__(self, platform: PlatformParams, horizon: int, dt: float, q, qv, r,
                 u_max: float, max_iter: int):
        osqp, sparse = _solver()
        self.platform, self.N, self.dt, self.u_max = platform, horizon, dt, u_max
        self.A = np.array([platform.a_lin, platform.a_lin, platform.a_rot])  # [1/s]
        N = horizon
        self.tau = dt * np.arange(N)[:, None]  # [s] the start of each step
        self.nz = 6 * N  # unknowns: z_1..z_N, then du_0..du_{N-1}
        rows, cols = self._pattern()
        # the order the matrix's values take in its compressed columns, found once
        order = sparse.coo_matrix((np.arange(1, len(rows) + 1, dtype=float), (rows, cols)),
                                  shape=(9 * N, 9 * N)).tocsc()
        self.to_csc = order.data.astype(int) - 1
        P = sparse.diags(np.concatenate([np.tile(np.concatenate([q, qv]), N), np.tile(r, N)]),
                         format='csc')
        self.n_eq = 6 * N
        values = self._values(np.zeros((N, 3)), np.zeros((N, 3)))
        A = sparse.csc_matrix((values[self.to_csc], order.indices, order.indptr), order.shape)
        self.solver = osqp.OSQP()
        self.solver.setup(P, np.zeros(9 * N), A, *self._bounds(np.zeros(6), np.zeros((N, 3))),
                          max_iter=max_iter, **SETTINGS)
        self.x = None  # the last solution, for the warm start
        self.iterations = 0  # the solver's, in the last period
        self.plan = np.zeros((horizon, 3))  # [V] the voltages planned in the last period

    def _pattern(self):
        """Return the rows and columns of every value of the constraint matrix."""
        N, rows, cols = self.N, [], []

        def block(r0, c0, r, c):
            rows.extend(r0 + np.asarray(r)), cols.extend(c0 + np.asarray(c))
        ii, jj = np.meshgrid(np.arange(6), np.arange(3), indexing='ij')
        ad_r = [0, 1, 2, 3, 4, 5, 0, 1, 2, 0, 1, 3, 4]  # -Ad_k: diagonal, dt I, the g column
        ad_c = [0, 1, 2, 3, 4, 5, 3, 4, 5, 2, 2, 2, 2]
        for k in range(N):
            block(6 * k, 6 * k, range(6), range(6))  # z_{k+1}
            if k:
                block(6 * k, 6 * (k - 1), ad_r, ad_c)  # -Ad_k z_k
            block(6 * k, self.nz + 3 * k, ii.ravel(), jj.ravel())  # -Bd_k du_k
        block(6 * N, self.nz, range(3 * N), range(3 * N))  # the voltage limits on du
        return np.array(rows), np.array(cols)

    def _values(self, theta_r, g):
        """Return the matrix's values in _pattern's order, for headings theta_r and g (N, 3)."""
        N, dt, p = self.N, self.dt, self.platform
        B = B_matrix(theta_r[:, 2], p)  # (N, 3, 3)
        Bd = np.concatenate([0.5 * dt * dt * B, dt * B], axis=1)  # (N, 6, 3)
        out = []
        for k in range(N):
            out.append(np.ones(6))
            if k:
                out.append(-np.concatenate([
                    [1.0, 1.0, 1.0], 1.0 + dt * self.A, [dt, dt, dt],
                    0.5 * dt * dt * g[k, :2], dt * g[k, :2]]))
            out.append(-Bd[k].ravel())
        out.append(np.ones(3 * N))
        return np.concatenate(out)

    def _bounds(self, first, u_r):
        """Return l and u: z_1 - Bd_0 du_0 = Ad_0 z_0 (``first``), the voltage limits on du."""
        eq = np.zeros(self.n_eq)
        eq[:6] = first
        return (np.concatenate([eq, (-self.u_max - u_r).ravel()]),
                np.concatenate([eq, (self.u_max - u_r).ravel()]))

    def compute(self, x1, x2, x_r, x_r_dot, x_r_ddot) -> ControlStep:
        ep, ev = errors(x1, x2, x_r, x_r_dot)
        r0, r1, r2 = np.array(x_r), np.array(x_r_dot), np.array(x_r_ddot)
        ref = r0 + r1 * self.tau + 0.5 * r2 * self.tau**2  # the reference ahead (N, 3)
        ref_v = r1 + r2 * self.tau
        a_ff = r2 - self.A * ref_v  # x_r'' - A x_r' [m/s^2, m/s^2, rad/s^2]
        u_r = np.einsum('kij,kj->ki', B_inv(ref[:, 2], self.platform), a_ff)  # [V]
        g = np.stack([-a_ff[:, 1], a_ff[:, 0], np.zeros(self.N)], axis=1)
        dt = self.dt
        ad0 = np.eye(6)  # the first step's Ad, from the measured z_0
        ad0[:3, 3:] = dt * np.eye(3)
        ad0[3:, 3:] += dt * np.diag(self.A)
        ad0[[0, 1, 3, 4], 2] += np.concatenate([0.5 * dt * dt * g[0, :2], dt * g[0, :2]])
        lo, hi = self._bounds(ad0 @ np.array(ep + ev), u_r)
        self.solver.update(Ax=self._values(ref, g)[self.to_csc], l=lo, u=hi)
        if self.x is not None:
            N = self.N
            z, du = self.x[:self.nz].reshape(N, 6), self.x[self.nz:].reshape(N, 3)
            self.solver.warm_start(x=np.concatenate([z[1:], z[-1:], du[1:], du[-1:]], axis=None))
        solution = self.solver.solve(raise_error=False)  # at max_iter: the iterate reached
        self.x, self.iterations = solution.x, solution.info.iter
        self.plan = u_r + self.x[self.nz:].reshape(self.N, 3)  # [V] over the horizon
        u = self.plan[0]
        alpha = tuple(float(c) for c in r1 + r2 * dt + self.x[3:6])  # x_r' + e_v at step 1
        return result(tuple(float(c) for c in np.clip(u, -self.u_max, self.u_max)), ep, ev,
                      alpha)


def _solver():
    """Return the modules osqp and scipy.sparse, or raise MissingExtra naming controller.law."""
    try:
        import osqp
        from scipy import sparse
    except ModuleNotFoundError:
        raise MissingExtra(LAW, 'mpc needs OSQP') from None
    return osqp, sparse


def make(platform: PlatformParams, params: dict) -> MPC:
    """Return the law with the controller.mpc.* parameters and plant.u_max."""
    return MPC(
        platform, params['controller.mpc.horizon'], params['controller.mpc.dt'],
        diagonal(params, 'controller.mpc.q'), diagonal(params, 'controller.mpc.qv'),
        diagonal(params, 'controller.mpc.r'), params['plant.u_max'],
        params['controller.mpc.max_iter'])
