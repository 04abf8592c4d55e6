"""What the Python QP backends of the RTI (OSQP, HPIPM) share: the sizes, the horizon's
compiled linearisation and the buffers the controller fills, laid out as the native solver's
(native.NativeRti), so the controller drives every backend the same way."""
from __future__ import annotations

import casadi as ca
import numpy as np

from flightstack.lib.nmpc import codegen
from flightstack.lib.nmpc.native import INFO, lin_function
from flightstack.lib.nmpc.ocp import Ocp


class QpWorkspace:
    def __init__(self, ocp: Ocp, key: str, cc: str | None, name: str):
        nx, nu, N, nc = ocp.nx, ocp.nu, ocp.N, ocp.nc
        self.nx, self.nu, self.np, self.N, self.nc = nx, nu, ocp.np, N, nc
        lin = lin_function(ocp.rom.rk4(ocp.cfg.rk4_substeps), nx, nu, ocp.np).map(N)
        ins = lin.mx_in()
        lin = ca.Function("rom_lin_map", ins, lin.call(ins))
        self._lin, compiled = codegen.compiled_function(lin, key, cc=cc)
        self.backend = name if compiled else f"{name}-vm"
        ncm = max(nc, 1)
        z = np.zeros
        self.x0, self.X, self.U = z(nx), z((N + 1, nx)), z((N, nu))
        self.P, self.dt = z((N, ocp.np)), z(N)
        self.Xref, self.Uref = z((N + 1, nx)), z((N, nu))
        self.Qw, self.Rw = z((N + 1, nx)), z((N, nu))
        self.lbu, self.ubu = z((N, nu)), z((N, nu))
        self.lc, self.uc, self.Zc = z((N, ncm)), z((N, ncm)), z(ncm)
        self.act_u, self.act_c = z((N, nu)), z((N, ncm))  # unused: these solvers keep no active set
        self.opt = np.zeros(9)  # native solver options; the backends read the proximal weights 4, 5
        self.info = z(len(INFO))
        self._sel = ocp.selection  # the soft-constrained combinations of the state

    def _linearise(self):
        """(x_next [N, nx], A [nx, N, nx], B [nx, N, nu]): rows i, then (k, j)."""
        N = self.N
        xn, A, B = self._lin(self.X[:N].T, self.U.T, self.P.T, self.dt[None, :])
        return (np.asarray(xn).T, np.asarray(A).reshape(self.nx, N, self.nx),
                np.asarray(B).reshape(self.nx, N, self.nu))
