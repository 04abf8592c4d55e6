"""ctypes wrapper of rti_pdas.c: one Gauss-Newton RTI step (linearise + Riccati PDAS QP).

The C file is compiled once per model/options together with the CasADi-generated ROM
derivatives (sizes baked in as macros), so a tick is one ctypes call on numpy buffers that
were bound at construction: fill the public arrays, call solve()."""
from __future__ import annotations

import ctypes
from pathlib import Path

import casadi as ca
import numpy as np

from flightstack.lib.nmpc import codegen

_SRC = Path(__file__).with_name("rti_pdas.c")
_DP = ctypes.POINTER(ctypes.c_double)

STATUS_OK, STATUS_MAX_ITER, STATUS_FACTOR_FAIL, STATUS_NAN = 0, 1, 2, 3
INFO = ("status", "iterations", "cost", "lin_s", "qp_s", "max_defect", "max_violation",
        "changes", "n_active", "lin_fail")


def lin_function(rk4: ca.Function, nx: int, nu: int, np_: int) -> ca.Function:
    """(x, u, p, dt) -> (x_next, A, B): one RK4 interval and its exact Jacobians."""
    x, u = ca.SX.sym("x", nx), ca.SX.sym("u", nu)
    p, dt = ca.SX.sym("p", np_), ca.SX.sym("dt")
    xn = rk4(x, u, p, dt)
    A = ca.densify(ca.jacobian(xn, x))
    B = ca.densify(ca.jacobian(xn, u))
    # cse: common subexpressions of the RK4 stages and their Jacobians are computed once
    return ca.Function("rom_lin", [x, u, p, dt], [xn, A, B], {"cse": True})


class NativeRti:
    def __init__(self, key: str, lin: ca.Function, nx: int, nu: int, np_: int, N: int,
                 idxbx, C=None, cc: str | None = None):
        self.nx, self.nu, self.np, self.N = nx, nu, np_, N
        idxbx = np.ascontiguousarray(idxbx, dtype=np.int32)
        self.nbx = int(idxbx.size)
        C = np.zeros((0, nx)) if C is None else np.ascontiguousarray(C, dtype=float)
        self.ng = int(C.shape[0])
        self.nc = self.nbx + self.ng
        ncm = max(self.nc, 1)
        src = _SRC.read_text()

        def write(tmpdir: Path) -> None:
            codegen.generate([lin], "rom_lin", tmpdir)
            (tmpdir / _SRC.name).write_text(src)

        defines = (f"-DNX={nx}", f"-DNU={nu}", f"-DNN={N}", f"-DNP={np_}", f"-DNBX={self.nbx}",
                   f"-DNG={self.ng}")
        units = [("rom_lin.c", codegen.GENERATED_CFLAGS), (_SRC.name, codegen.KERNEL_CFLAGS + defines)]
        lib_path = codegen.build_shared(f"{key}:{src}", "m4_nmpc_rti", write, units, cc=cc)
        if lib_path is None:
            raise RuntimeError("the native RTI solver needs a C compiler")
        lib = ctypes.CDLL(str(lib_path))
        lib.rti_create.restype = ctypes.c_void_p
        lib.rti_create.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
        lib.rti_bind.argtypes = [ctypes.c_void_p] + [ctypes.c_void_p] * 18
        lib.rti_solve.argtypes = [ctypes.c_void_p]
        lib.rti_solve.restype = ctypes.c_int
        lib.rti_linearise.argtypes = [ctypes.c_void_p, ctypes.c_int, _DP, _DP, _DP]
        lib.rti_free.argtypes = [ctypes.c_void_p]
        self._lib = lib
        Cbuf = C if self.ng else np.zeros((1, nx))
        ib = idxbx if self.nbx else np.zeros(1, dtype=np.int32)
        self._h = lib.rti_create(ib.ctypes.data, Cbuf.ctypes.data)
        if not self._h:
            raise RuntimeError("rti_create failed")
        z = np.zeros
        self.x0 = z(nx)
        self.X = z((N + 1, nx))
        self.U = z((N, nu))
        self.P = z((N, np_))
        self.dt = z(N)
        self.Xref = z((N + 1, nx))
        self.Uref = z((N, nu))
        self.Qw = z((N + 1, nx))
        self.Rw = z((N, nu))
        self.lbu = z((N, nu))
        self.ubu = z((N, nu))
        self.lc = z((N, ncm))
        self.uc = z((N, ncm))
        self.Zc = z(ncm)
        self.act_u = z((N, nu))
        self.act_c = z((N, ncm))
        # opt (see rti_bind in rti_pdas.c). Soft limits: penalised once violated and released
        # once inside, both at 1e-9 rad. Margins of 1e-4 / 5e-5 rad save one PDAS iteration a
        # tick on the rotor-loss bench (4 -> 3, median) but bias the plan: stage2-waypoints'
        # peak cross-track doubled (0.10 -> 0.20 m) and its altitude error after the complete
        # loss tripled (0.028 -> 0.091 m), so the exact set is kept.
        self.opt = np.array([12.0, 1e-9, 1e-6, 1e-9, 0.0, 0.0, 3.0, 0.0, 1e-9])
        self.info = z(len(INFO))
        bufs = (self.x0, self.X, self.U, self.P, self.dt, self.Xref, self.Uref, self.Qw, self.Rw,
                self.lbu, self.ubu, self.lc, self.uc, self.Zc, self.act_u, self.act_c, self.opt,
                self.info)
        self._bufs = bufs  # C holds their addresses: keep them alive and never rebind
        lib.rti_bind(self._h, *[b.ctypes.data for b in bufs])
        self.lib_path = lib_path

    def solve(self) -> int:
        return int(self._lib.rti_solve(self._h))

    def info_dict(self) -> dict:
        return dict(zip(INFO, self.info.tolist()))

    def linearise(self, k: int):
        xn = np.zeros(self.nx)
        A = np.zeros((self.nx, self.nx), order="F")
        B = np.zeros((self.nx, self.nu), order="F")
        self._lib.rti_linearise(self._h, k, xn.ctypes.data_as(_DP), A.ctypes.data_as(_DP),
                                B.ctypes.data_as(_DP))
        return xn, A, B

    def __del__(self):
        h, lib = getattr(self, "_h", None), getattr(self, "_lib", None)
        if h and lib is not None:
            lib.rti_free(h)
            self._h = None
