"""Self-contained helpers for the StateFeedbackController FMU tests.

Everything the tests compare the FMU against is computed here from
docs/model.md alone (the linearization of section 4 written out in numpy,
an independent nonlinear right-hand side of section 3 for a finite-difference
check), never from the Rust code or the FMU's own output.

The FMU is driven through ``fmpy.fmi2.FMU2Slave`` with a logger callback that
records every message, so tests can assert on what the FMU says.

This module only imports numpy and fmpy at top level so that a child process
(used for the error cases) starts quickly.
"""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

import fmpy_logger_proxy
import reference

import fmpy
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (  # noqa: F401 (the status codes are re-exported for the tests)
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2Error,
    fmi2OK,
    fmi2Warning,
)

ROOT = Path(__file__).resolve().parent.parent
FMU_PATH = ROOT / "dist" / "StateFeedbackController.fmu"
TESTS_DIR = Path(__file__).resolve().parent

# Table 2 (docs/model.md section 2): the parameters that enter the design model (from the suite's one
# oracle of the physics, tests/reference.py).
TABLE2 = {
    name: reference.TABLE2[name]
    for name in ("m2", "l1", "c2", "J1", "J2", "Rm", "Kb", "Kt", "g", "b1", "b2")
}

DESIGN = {"pole_placement": 1, "lqr": 2, "dlqr": 3, "manual": 4, "mpc": 5}

PAPER_POLES = [complex(-2, 1), complex(-2, -1), complex(-5, 3), complex(-5, -3)]
Q1 = (1.0, 1.0, 1.0, 1.0)
Q2 = (15.0, 1.0, 1.0, 1.0)
Q3 = (100.0, 20.0, 10.0, 1.0)


# --------------------------------------------------------------------------
# The oracle: docs/model.md section 4 (and section 3 for a cross-check)
# --------------------------------------------------------------------------


def plant_params(**changes) -> dict:
    unknown = set(changes) - set(TABLE2)
    if unknown:
        raise KeyError(f"not a design-model parameter: {sorted(unknown)}")
    return {**TABLE2, **changes}


def linearize(p: dict) -> tuple[np.ndarray, np.ndarray]:
    """A, B (B as a column) of docs/model.md section 4, with the viscous friction terms."""
    a, b = reference.linearization(p)
    return a, b.reshape(4, 1)


def rhs(x, u, p: dict) -> np.ndarray:
    """Nonlinear dx/dt of docs/model.md section 3."""
    return reference.rhs(0.0, x, u, p)


def ctrb(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    cols = [B]
    for _ in range(A.shape[0] - 1):
        cols.append(A @ cols[-1])
    return np.hstack(cols)


def rel_err(actual, expected) -> float:
    """max_i |a_i - e_i| / |e_i| (entries with e_i = 0 use the absolute error)."""
    a = np.asarray(actual, dtype=complex).ravel()
    e = np.asarray(expected, dtype=complex).ravel()
    scale = np.where(np.abs(e) > 0, np.abs(e), 1.0)
    return float(np.max(np.abs(a - e) / scale))


def sort_poles(poles) -> np.ndarray:
    """The FMU's documented order: by real part, then imaginary part."""
    return np.array(sorted(np.asarray(poles, dtype=complex), key=lambda z: (z.real, z.imag)))


def match_poles(actual, expected) -> float:
    """Largest distance (relative to |expected|) in a greedy nearest matching of two pole sets."""
    rest = list(np.asarray(expected, dtype=complex))
    worst = 0.0
    for z in np.asarray(actual, dtype=complex):
        i = int(np.argmin([abs(z - w) for w in rest]))
        worst = max(worst, abs(z - rest[i]) / max(abs(rest[i]), 1e-300))
        rest.pop(i)
    return worst


def lapack_eig_bounds(m):
    """Eigenvalues of m from LAPACK (numpy) and the error bound LAPACK states for each:
    eps ||m||_2 / s_i, with s_i = |y_i^H x_i| / (|y_i| |x_i|) the reciprocal condition number of
    eigenvalue i (left and right eigenvectors y_i, x_i; LAPACK Users' Guide, section 4.8).
    The bound is first order: compare with a margin of a few times it. How close numpy's
    eigenvalues come within it depends on the machine's OpenBLAS kernel."""
    import scipy.linalg

    m = np.asarray(m, dtype=float)
    values, left, right = scipy.linalg.eig(m, left=True, right=True)
    s = np.abs(np.einsum("ij,ij->j", left.conj(), right)) / (
        np.linalg.norm(left, axis=0) * np.linalg.norm(right, axis=0))
    bound = np.finfo(float).eps * np.linalg.norm(m, 2) / s
    return values, bound


def within_lapack_bounds(actual, m, margin=16.0):
    """Largest |actual_i - lambda_i| / (margin * bound_i) over a nearest matching of the poles
    `actual` to the eigenvalues of m (<= 1: every pole within its margin of LAPACK's bound)."""
    values, bound = lapack_eig_bounds(m)
    rest = list(range(len(values)))
    worst = 0.0
    for z in np.asarray(actual, dtype=complex):
        i = min(rest, key=lambda j: abs(z - values[j]))
        worst = max(worst, abs(z - values[i]) / (margin * bound[i]))
        rest.remove(i)
    return worst


# --------------------------------------------------------------------------
# Driving the FMU
# --------------------------------------------------------------------------

_EXTRACTED: dict[str, object] = {}


def extracted():
    """(unzip dir, model description) of a private copy of the FMU, made once per process.

    Other engineers rebuild dist/ while tests run; a private copy keeps one run on one binary.
    """
    if "dir" not in _EXTRACTED and os.environ.get("CONTROLLER_FMU_COPY"):
        # a child process (run_in_subprocess, the hostile suite): use the parent's copy (same binary)
        copy = os.environ["CONTROLLER_FMU_COPY"]
        _EXTRACTED["fmu"] = copy
        _EXTRACTED["dir"] = os.path.join(os.path.dirname(copy), "x")
        _EXTRACTED["md"] = fmpy.read_model_description(copy)
    if "dir" not in _EXTRACTED:
        if not FMU_PATH.exists():
            raise FileNotFoundError(f"{FMU_PATH} is missing: run ./scripts/build")
        tmp = tempfile.mkdtemp(prefix="ctl_fmu_")
        atexit.register(shutil.rmtree, tmp, ignore_errors=True)
        copy = Path(tmp) / FMU_PATH.name
        for attempt in range(5):  # dist/ may be being rewritten by a concurrent build
            shutil.copyfile(FMU_PATH, copy)
            try:
                with zipfile.ZipFile(copy) as z:
                    if z.testzip() is None:
                        break
            except zipfile.BadZipFile:
                pass
            time.sleep(2.0)
        _EXTRACTED["fmu"] = str(copy)
        _EXTRACTED["dir"] = fmpy.extract(str(copy), unzipdir=os.path.join(tmp, "x"))
        _EXTRACTED["md"] = fmpy.read_model_description(str(copy))
    return _EXTRACTED["dir"], _EXTRACTED["md"]


def fmu_copy_path() -> str:
    extracted()
    return _EXTRACTED["fmu"]


class Controller:
    """One instance of the controller FMU with a recording logger.

    ``messages`` collects (status, category, text) of every fmi2CallbackLogger call.
    ``categories`` switches on just those log categories (fmi2SetDebugLogging) on an
    instance created with loggingOn = False; errors are logged regardless.
    fmpy raises FMICallException for statuses above fmi2Warning; ``call`` returns the
    status code instead, so tests can assert it.
    """

    def __init__(self, logging_on: bool = False, instance_name: str = "ctl", categories=None):
        unzipdir, md = extracted()
        self.md = md
        self.vars = {v.name: v for v in md.modelVariables}
        self.vr = {name: v.valueReference for name, v in self.vars.items()}
        self.messages: list[tuple[int, str, str]] = []

        def log(_env, _name, status, category, message):
            self.messages.append(
                (int(status), (category or b"").decode(), (message or b"").decode(errors="replace"))
            )

        cb = fmi2CallbackFunctions()
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
        # fmpy's native proxy formats the printf-style message before calling Python; its
        # one process-wide logger is fmpy_logger_proxy's dispatcher, which routes to `log`.
        self._log_key = fmpy_logger_proxy.route(cb, log)
        self._callbacks = cb
        self.fmu = FMU2Slave(
            guid=md.guid,
            unzipDirectory=unzipdir,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=instance_name,
        )
        self.fmu.instantiate(callbacks=cb, loggingOn=logging_on)
        self.freed = False
        if categories:
            self.fmu.setDebugLogging(True, list(categories))

    # -- calls returning the status ------------------------------------------------
    @staticmethod
    def call(f, *args) -> int:
        try:
            r = f(*args)
        except FMICallException as e:
            return int(e.status)
        return int(r) if isinstance(r, int) else fmi2OK

    def set(self, **values) -> None:
        """Set parameters/inputs by name (Real, or Integer/Enumeration); raises on error."""
        for name, value in values.items():
            v = self.vars[name]
            if v.type in ("Integer", "Enumeration"):
                self.fmu.setInteger([v.valueReference], [int(value)])
            elif v.type == "Real":
                self.fmu.setReal([v.valueReference], [float(value)])
            elif v.type == "Boolean":
                self.fmu.setBoolean([v.valueReference], [bool(value)])
            else:
                raise TypeError(f"{name}: {v.type}")

    def set_status(self, name: str, value) -> int:
        """Set one variable and return the fmi2Status (no exception)."""
        v = self.vars[name]
        if v.type in ("Integer", "Enumeration"):
            return self.call(self.fmu.setInteger, [v.valueReference], [int(value)])
        return self.call(self.fmu.setReal, [v.valueReference], [float(value)])

    def real(self, *names) -> list[float]:
        return self.fmu.getReal([self.vr[n] for n in names])

    def integer(self, *names) -> list[int]:
        return self.fmu.getInteger([self.vr[n] for n in names])

    def setup(self, start_time: float = 0.0) -> None:
        self.fmu.setupExperiment(startTime=start_time)
        self.fmu.enterInitializationMode()

    def exit_init(self) -> int:
        return self.call(self.fmu.exitInitializationMode)

    def initialize(self, start_time: float = 0.0, **params) -> None:
        """setup, enter init, set params, exit init (raises if anything fails)."""
        self.setup(start_time)
        self.set(**params)
        status = self.exit_init()
        if status != fmi2OK:
            raise AssertionError(f"exitInitializationMode returned {status}: {self.messages}")

    def gains(self) -> np.ndarray:
        return np.array(self.real("K1", "K2", "K3", "K4"))

    def closed_loop_poles(self) -> np.ndarray:
        re = self.real("cl_re_1", "cl_re_2", "cl_re_3", "cl_re_4")
        im = self.real("cl_im_1", "cl_im_2", "cl_im_3", "cl_im_4")
        return np.array(re) + 1j * np.array(im)

    def set_inputs(self, x, theta1_ref: float = 0.0) -> None:
        names = ("theta1", "theta2", "omega1", "omega2", "theta1_ref")
        self.fmu.setReal([self.vr[n] for n in names], [float(v) for v in (*x, theta1_ref)])

    def u(self) -> float:
        return self.real("u")[0]

    def step(self, t: float, h: float) -> int:
        # FMU2Slave.doStep drops the status; the raw call returns it (and still
        # raises FMICallException above fmi2Warning).
        return self.call(self.fmu.fmi2DoStep, self.fmu.component, t, h, 1)

    def free(self) -> None:
        if not self.freed:
            self.freed = True
            try:
                self.fmu.terminate()
            except FMICallException:
                pass
            self.fmu.freeInstance()
            fmpy_logger_proxy.release(self._log_key)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.free()


def design_params(
    method: str,
    plant: dict | None = None,
    poles=None,
    q=None,
    r: float | None = None,
    ts: float | None = None,
) -> dict:
    """FMU parameter dict for one design."""
    out: dict = {"design": DESIGN[method]}
    if plant is not None:
        out.update(plant)
    if poles is not None:
        for i, z in enumerate(poles, start=1):
            out[f"p{i}_re"] = complex(z).real
            out[f"p{i}_im"] = complex(z).imag
    if q is not None:
        out.update({f"q{i}": float(v) for i, v in enumerate(q, start=1)})
    if r is not None:
        out["r"] = float(r)
    if ts is not None:
        out["sample_period"] = float(ts)
    return out


def fmu_design(**params):
    """(K, closed-loop poles, ctrb_rank, ctrb_cond, messages) of one initialized instance."""
    with Controller() as c:
        c.initialize(**params)
        return (
            c.gains(),
            c.closed_loop_poles(),
            c.integer("ctrb_rank")[0],
            c.real("ctrb_cond")[0],
            list(c.messages),
        )


# --------------------------------------------------------------------------
# Subprocess runner for the error cases
# --------------------------------------------------------------------------


def failing_init_scenario(set_calls, fix_calls=None) -> dict:
    """Runs in the child: sets the values one by one, then exits initialization.

    ``set_calls`` is a list of (name, value); every status is recorded. If all of them
    succeed, fmi2ExitInitializationMode is called. If ``fix_calls`` is given and that call
    failed, the fix values are set and fmi2ExitInitializationMode is tried again (the
    instance is documented to stay in initialization mode after a failed design), and the
    gains after the retry are returned.
    """
    c = Controller()
    c.setup()
    out = {"set": [c.set_status(n, v) for n, v in set_calls], "exit": None}
    if all(s == fmi2OK for s in out["set"]):
        out["exit"] = c.exit_init()
    out["messages"] = list(c.messages)
    if fix_calls is not None and out["exit"] not in (None, fmi2OK):
        out["fix_set"] = [c.set_status(n, v) for n, v in fix_calls]
        out["retry_exit"] = c.exit_init()
        if out["retry_exit"] == fmi2OK:
            out["retry_K"] = [float(k) for k in c.gains()]
        out["retry_messages"] = list(c.messages[len(out["messages"]) :])
    c.fmu.freeInstance()
    return out


def run_in_subprocess(func_name: str, *args, timeout: float = 60.0):
    """``controller_helpers.<func_name>(*args)`` in a child process (tests/isolation.py); its result.

    A crash (segfault, abort, panic across the FFI) in the FMU then fails the calling test
    with the signal or the child's traceback instead of killing pytest.
    """
    import isolation

    return isolation.in_child(globals()[func_name], *args, env={"CONTROLLER_FMU_COPY": fmu_copy_path()},
                              timeout=timeout)


# --------------------------------------------------------------------------
# Extended-precision (x87 long double, eps ~1e-19) reference designs
#
# Used to decide who is right when the FMU and python-control differ by more than
# round-off: both work in double precision, this works with ~3 more digits, starting
# from python-control's answer and refining it by Newton's method.
# --------------------------------------------------------------------------

LD = np.longdouble


def ld_solve(M, b):
    """Gaussian elimination with partial pivoting in long double."""
    M = np.array(M, dtype=LD)
    b = np.array(b, dtype=LD)
    n = M.shape[0]
    vec = b.ndim == 1
    if vec:
        b = b[:, None]
    for k in range(n):
        p = k + int(np.argmax(np.abs(M[k:, k])))
        if p != k:
            M[[k, p]] = M[[p, k]]
            b[[k, p]] = b[[p, k]]
        f = M[k + 1 :, k] / M[k, k]
        M[k + 1 :, k:] -= np.outer(f, M[k, k:])
        b[k + 1 :] -= np.outer(f, b[k])
    x = np.zeros_like(b)
    for k in range(n - 1, -1, -1):
        x[k] = (b[k] - M[k, k + 1 :] @ x[k + 1 :]) / M[k, k]
    return x[:, 0] if vec else x


def ld_linearize(p: dict):
    """``linearize`` evaluated in long double."""
    return linearize({k: LD(v) for k, v in p.items()})


def ld_expm(M):
    """exp(M) by scaling and squaring of a Taylor series, in long double."""
    M = np.array(M, dtype=LD)
    norm = float(np.max(np.sum(np.abs(M), axis=1)))
    s = max(0, int(np.ceil(np.log2(norm / 0.25))) if norm > 0 else 0)
    X = M / LD(2) ** s
    E = np.eye(M.shape[0], dtype=LD)
    term = np.eye(M.shape[0], dtype=LD)
    for k in range(1, 30):
        term = term @ X / LD(k)
        E = E + term
    for _ in range(s):
        E = E @ E
    return E


def ld_zoh(A, B, ts):
    n, m = B.shape
    M = np.zeros((n + m, n + m), dtype=LD)
    M[:n, :n] = A
    M[:n, n:] = B
    E = ld_expm(M * LD(ts))
    return E[:n, :n], E[:n, n:]


def ld_care(A, B, Q, R, K0, iterations: int = 12):
    """Stabilizing CARE gain by Kleinman's Newton iteration from a stabilizing K0."""
    n = A.shape[0]
    A, B, Q = (np.array(M, dtype=LD) for M in (A, B, Q))
    R = LD(R)
    K = np.array(K0, dtype=LD).reshape(1, n)
    I = np.eye(n, dtype=LD)
    for _ in range(iterations):
        F = A - B @ K
        # F' X + X F = -(Q + K' R K), column-major vec: (I kron F' + F' kron I) vec X
        L = np.kron(I, F.T) + np.kron(F.T, I)
        rhs_ = -(Q + R * K.T @ K)
        X = ld_solve(L, rhs_.T.ravel()).reshape(n, n).T
        X = (X + X.T) / 2
        K = (B.T @ X) / R
    return K.ravel(), X


def ld_dare(Ad, Bd, Q, R, K0, iterations: int = 12):
    """Stabilizing DARE gain by Hewer's Newton iteration from a stabilizing K0."""
    n = Ad.shape[0]
    Ad, Bd, Q = (np.array(M, dtype=LD) for M in (Ad, Bd, Q))
    R = LD(R)
    K = np.array(K0, dtype=LD).reshape(1, n)
    I = np.eye(n * n, dtype=LD)
    for _ in range(iterations):
        F = Ad - Bd @ K
        # X - F' X F = Q + K' R K
        L = I - np.kron(F.T, F.T)
        rhs_ = Q + R * K.T @ K
        X = ld_solve(L, rhs_.T.ravel()).reshape(n, n).T
        X = (X + X.T) / 2
        K = (Bd.T @ X @ Ad) / (R + (Bd.T @ X @ Bd)[0, 0])
    return K.ravel(), X


def ld_place(A, B, poles):
    """Ackermann's formula K = e_n' C^-1 phi(A) in long double (single input)."""
    n = A.shape[0]
    A = np.array(A, dtype=LD)
    B = np.array(B, dtype=LD)
    # desired characteristic polynomial, multiplied out in long double
    # (a complex pole and its conjugate as one real quadratic factor)
    rest = [complex(z) for z in poles]
    poly = np.array([LD(1)])
    while rest:
        z = rest.pop(0)
        if z.imag == 0:
            poly = np.convolve(poly, np.array([LD(1), -LD(z.real)]))
        else:
            rest.remove(z.conjugate())
            re, im = LD(z.real), LD(z.imag)
            poly = np.convolve(poly, np.array([LD(1), -2 * re, re * re + im * im]))
    # phi(A) = sum_j poly[n - j] A^j
    phi = np.zeros((n, n), dtype=LD)
    for j in range(n + 1):
        phi += poly[n - j] * _ld_mpow(A, j)
    C = np.hstack([_ld_mpow(A, k) @ B for k in range(n)])
    en = np.zeros(n, dtype=LD)
    en[-1] = 1
    # K = e_n' C^-1 phi(A)  <=>  C' y = e_n, K = y' phi(A)
    y = ld_solve(C.T, en)
    return y @ phi


def _ld_mpow(A, k):
    P = np.eye(A.shape[0], dtype=LD)
    for _ in range(k):
        P = P @ A
    return P
