"""The 1 kHz control step compiled with numba: PID + RK4 + derivatives + tension/error checks.

:meth:`~cdpr_controller_sim.experiment.ControllerSimulation._run_steps` (numpy, the oracle)
spends ~75 µs of CPU a step in Python and numpy calls for m = 8: the PID's (5m × 6m) product,
four RK4 stages of the feature-matrix derivative (:meth:`.prototype.VirtualPrototype._stage`),
the tension extremes and the error statistics. :func:`kernel` (compiled from :func:`_run_block_py`) runs **a block of steps** of
that loop in compiled code, with the same algebra written per cable (no feature matrix: the
cable length from ``c + R b' − a``, its rate from ``(c + R b' − a) · (v + (R ω) × R b') / l``,
the same Kelvin–Voigt law, Newton–Euler, q̇ = ½ q ⊗ ω, the same RK4 combination and the same
quaternion renormalization every 64 steps), and returns to Python for everything that is not
arithmetic: a fault to monitor (a tension out of [t_min, t_max], the tracking-error limit, a
debounce in progress, a NaN), a collision check due, a reference window to load, the end of a
stop or of the trajectory, the log buffer full. The Python loop
(:meth:`~cdpr_controller_sim.experiment.ControllerSimulation._run_steps_compiled`) sizes the
block so that none of those happens inside it, so both loops take the same decisions at the
same steps (``tests/unit/controller/test_stepjit.py`` runs whole trajectories both ways, with
and without faults, stops and collisions, and compares states, tensions, logs and faults).

Only the point-exit prototype is compiled; a robot with exit pulleys or an encoder model
(:meth:`.prototype.VirtualPrototype._stage_general`) runs the numpy loop.

The switch (like :mod:`cdpr_model.margins.jit` and :mod:`cdpr_planner.backend`): numba when it
is importable and ``CDPR_SIM_JIT`` is not ``0``/``false``/``no``/``off``; :func:`select` /
:func:`using` change the default for the simulations built afterwards, and
``ControllerSimulation(..., step_backend="numpy")`` picks one explicitly. The kernel is compiled
lazily (``cache=True``: only the first process after an install compiles, later ones load it
from numba's cache); :func:`warm_up` does it now (controller_node calls it before "ready").
"""
from __future__ import annotations

import contextlib
import importlib.util
import math
import os
import time
from typing import Any, Callable, Iterator

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

#: numba importable and not switched off by ``CDPR_SIM_JIT``
AVAILABLE = (importlib.util.find_spec("numba") is not None
             and os.environ.get("CDPR_SIM_JIT", "1").strip().lower() not in ("0", "false", "no", "off"))
#: seconds the first compile (or cache load) of this process took (None: not yet)
compile_seconds: float | None = None
#: blocks run by the compiled kernel in this process (tests read it to prove which path ran)
calls: dict[str, int] = {"blocks": 0}

_BACKENDS = ("numba", "numpy")
_default = "numba" if AVAILABLE else "numpy"

# event codes returned by the kernel (its 2nd output)
EVENT_NONE = 0       # the block ran to its end (or the log buffer filled up at its last step)
EVENT_MONITOR = 1    # the last step's physics is done; Python monitors it, then finishes the step


def current() -> str:
    """The step backend new simulations take: ``"numba"`` or ``"numpy"``."""
    return _default


def resolve(name: str | None) -> str:
    """``None``/``"auto"`` → the current default; ``"numba"`` (ValueError when not available) or ``"numpy"``."""
    if name is None:
        return _default
    if name == "auto":
        return "numba" if AVAILABLE else "numpy"
    if name not in _BACKENDS:
        raise ValueError(f"unknown simulator step backend {name!r}; expected 'numba', 'numpy' or 'auto'")
    if name == "numba" and not AVAILABLE:
        raise ValueError("the numba step is not available (numba not installed, or CDPR_SIM_JIT=0)")
    return name


def select(name: str) -> str:
    """Make ``"numba"``, ``"numpy"`` or ``"auto"`` the default of the simulations built afterwards."""
    global _default
    _default = resolve(name)
    return _default


@contextlib.contextmanager
def using(name: str) -> Iterator[str]:
    """``with using("numpy"): ...`` — simulations built inside take that backend."""
    global _default
    before = _default
    try:
        yield select(name)
    finally:
        _default = before


# ----------------------------------------------------------------------------------- kernel
def _stage_py(xs: Array, tau: Array, a: Array, bc: Array, pc: Array, out: Array, tn_out: Array) -> None:
    """``(dt/2) ẋ`` of the point-exit prototype at stage state ``xs`` under torques ``tau``.

    ``pc`` = [g, g/M, g·gravity, g/2, κ, EA, g·EA·ρ²/J, g·ρ/J, g·b/J, diagonal?, I (9), g I⁻¹ (9),
    I_diag (3), g/I_diag (3), c_p (3)]; leaves t/EA in ``tn_out``."""
    m = a.shape[0]
    g, gm, ggrav, gq, kap, ea = pc[0], pc[1], pc[2], pc[3], pc[4], pc[5]
    gten, gtau, gfric = pc[6], pc[7], pc[8]
    cx, cy, cz = xs[0], xs[1], xs[2]
    qx, qy, qz, qw = xs[3], xs[4], xs[5], xs[6]
    vx, vy, vz = xs[7], xs[8], xs[9]
    wx, wy, wz = xs[10], xs[11], xs[12]
    k = 1.0 / math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    x, y, z, w = qx * k, qy * k, qz * k, qw * k
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx_, wy_, wz_ = w * x, w * y, w * z
    r00, r01, r02 = 1 - 2 * (yy + zz), 2 * (xy - wz_), 2 * (xz + wy_)
    r10, r11, r12 = 2 * (xy + wz_), 1 - 2 * (xx + zz), 2 * (yz - wx_)
    r20, r21, r22 = 2 * (xz - wy_), 2 * (yz + wx_), 1 - 2 * (xx + yy)
    ox = r00 * wx + r01 * wy + r02 * wz                     # R ω (ω in F_p)
    oy = r10 * wx + r11 * wy + r12 * wz
    oz = r20 * wx + r21 * wy + r22 * wz
    sfx = sfy = sfz = 0.0                                    # Σ w_i (B_i − A_i), w_i = (t_i/EA)/l_i
    smx = smy = smz = 0.0                                    # Σ w_i R b'_i × (B_i − A_i)
    for i in range(m):
        bx, by, bz = bc[i, 0], bc[i, 1], bc[i, 2]
        rbx = r00 * bx + r01 * by + r02 * bz
        rby = r10 * bx + r11 * by + r12 * bz
        rbz = r20 * bx + r21 * by + r22 * bz
        dx = cx + rbx - a[i, 0]
        dy = cy + rby - a[i, 1]
        dz = cz + rbz - a[i, 2]
        length = math.sqrt(dx * dx + dy * dy + dz * dz)
        bdx = vx + (oy * rbz - oz * rby)                     # Ḃ = v + (R ω) × R b'
        bdy = vy + (oz * rbx - ox * rbz)
        bdz = vz + (ox * rby - oy * rbx)
        ldot = (dx * bdx + dy * bdy + dz * bdz) / length
        lam = xs[13 + i]
        lamd = xs[13 + m + i]
        tn = ((length - lam) + kap * (ldot - lamd)) / lam
        if not tn > 0.0:                                     # a cable cannot push (NaN stays NaN below)
            tn = 0.0 if tn <= 0.0 else tn
        tn_out[i] = tn
        wi = tn / length
        sfx += wi * dx
        sfy += wi * dy
        sfz += wi * dz
        smx += wi * (rby * dz - rbz * dy)
        smy += wi * (rbz * dx - rbx * dz)
        smz += wi * (rbx * dy - rby * dx)
        out[13 + i] = g * lamd
        out[13 + m + i] = tn * gten - tau[i] * gtau - lamd * gfric
    fx = -ea * sfx * gm
    fy = -ea * sfy * gm
    fz = -ea * sfz * gm - ggrav
    # moment about the CoM in F_b (−EA Σ w R b' × (B − A)), into F_p
    mwx, mwy, mwz = -ea * smx, -ea * smy, -ea * smz
    mx = r00 * mwx + r10 * mwy + r20 * mwz
    my = r01 * mwx + r11 * mwy + r21 * mwz
    mz = r02 * mwx + r12 * mwy + r22 * mwz
    if pc[9] != 0.0:
        hx, hy, hz = pc[28] * wx, pc[29] * wy, pc[30] * wz
        ax = (mx - (wy * hz - wz * hy)) * pc[31]
        ay = (my - (wz * hx - wx * hz)) * pc[32]
        az = (mz - (wx * hy - wy * hx)) * pc[33]
    else:
        hx = pc[10] * wx + pc[11] * wy + pc[12] * wz
        hy = pc[13] * wx + pc[14] * wy + pc[15] * wz
        hz = pc[16] * wx + pc[17] * wy + pc[18] * wz
        ex = mx - (wy * hz - wz * hy)
        ey = my - (wz * hx - wx * hz)
        ez = mz - (wx * hy - wy * hx)
        ax = pc[19] * ex + pc[20] * ey + pc[21] * ez
        ay = pc[22] * ex + pc[23] * ey + pc[24] * ez
        az = pc[25] * ex + pc[26] * ey + pc[27] * ez
    out[0] = g * vx
    out[1] = g * vy
    out[2] = g * vz
    out[3] = gq * (qw * wx + qy * wz - qz * wy)
    out[4] = gq * (qw * wy + qz * wx - qx * wz)
    out[5] = gq * (qw * wz + qx * wy - qy * wx)
    out[6] = -gq * (qx * wx + qy * wy + qz * wz)
    out[7] = fx
    out[8] = fy
    out[9] = fz
    out[10] = ax
    out[11] = ay
    out[12] = az


def _run_block_py(x: Array, ctl: Array, base: int, row_hi: int, k0: int, nmax: int, integral: Array,
                  gains: Array, a: Array, bc: Array, pc: Array, norm: NDArray[np.int64], ptime: Array,
                  limits: Array, flags: NDArray[np.int64], stats: Array,
                  log_x: Array, log_tens: Array, log_tau: Array, log_k: NDArray[np.int64],
                  x_prev: Array, tens: Array, tau: Array, err: Array, sat: NDArray[np.bool_],
                  work: Array, chk_x: Array, chk_k: NDArray[np.int64]) -> tuple[int, int, int, int, float]:
    """Up to ``nmax`` control steps from step ``k0``, in place on ``x`` (state), ``integral``
    (the PID's ∫e), ``norm`` (steps since the last renormalization), ``ptime`` (the prototype's
    clock), ``stats`` ([Σe², n_err, max|e|, t_lo, t_hi]).

    The control row of step k is ``ctl[min(max(k − base, 0), row_hi)]`` = [τ_ff | λ_ref | λ̇_ref].
    ``gains`` = [1, −(kp + ki dt), −kd, kp + ki dt, kd, −ki, dt, τ_max]; ``limits`` = [t_min,
    t_max, err_limit]; ``flags`` = [moving, monitored, counting, log_on, n_log, log_room, n_coll,
    check_room]: with ``n_coll`` > 0 the platform pose (7) after each step k ≡ 0 (mod n_coll) —
    the pose the collision monitor checks — is recorded in ``chk_x`` (its step count k + 1 in
    ``chk_k``), and the block ends when ``check_room`` are recorded.

    Returns ``(steps completed, event, logged rows, recorded checks, max|e| of the last step)``; with
    ``EVENT_MONITOR`` the step after the completed ones has its physics done (``x``,
    ``tens``, ``tau``, ``err``, its pre-step state in ``x_prev``) and waits for Python."""
    m = a.shape[0]
    n = x.shape[0]
    moving, monitored, counting, log_on, n_log, log_room = flags[0], flags[1], flags[2], flags[3], flags[4], flags[5]
    n_coll, chk_room = flags[6], flags[7]
    checked = 0
    t_min, t_max, err_limit = limits[0], limits[1], limits[2]
    c_ff, c_ref, c_refd, c_lam, c_lamd, c_int, dt, lim = (gains[0], gains[1], gains[2], gains[3], gains[4],
                                                          gains[5], gains[6], gains[7])
    ea = pc[5]
    g1 = work[0]
    g2 = work[1]
    g3 = work[2]
    g4 = work[3]
    xs = work[4]
    newint = work[5]
    tn = work[6]
    sum_sq, n_err, err_max, t_lo, t_hi = stats[0], stats[1], stats[2], stats[3], stats[4]
    logged = 0
    event = EVENT_NONE
    emax = 0.0
    done = 0
    third = 1.0 / 3.0
    while done < nmax:
        k = k0 + done
        r = k - base
        if r < 0:
            r = 0
        if r > row_hi:
            r = row_hi
        # --- PID (pid.CablePid.command): raw torque, error, max |e|, conditional integration
        emax = -math.inf
        first = True
        for i in range(m):
            lref = ctl[r, m + i]
            lam = x[13 + i]
            e = lref - lam
            raw = (c_ff * ctl[r, i] + c_ref * lref + c_refd * ctl[r, 2 * m + i] + c_lam * lam
                   + c_lamd * x[13 + m + i] + c_int * integral[i])
            err[i] = e
            tau[i] = raw
            newint[i] = integral[i] + dt * lref - dt * lam
            if first:
                emax = e
                first = False
            elif e > emax:
                emax = e
        top = tau[0]                                          # max over [raw, −raw] as Python's max()
        for i in range(1, m):
            if tau[i] > top:
                top = tau[i]
        for i in range(m):
            if -tau[i] > top:
                top = -tau[i]
            if -err[i] > emax:                                # max over [e, −e] likewise
                emax = -err[i]
        if top <= lim:
            for i in range(m):
                integral[i] = newint[i]
                sat[i] = False
        else:
            for i in range(m):
                raw = tau[i]
                t = raw
                if t < -lim:
                    t = -lim
                if t > lim:
                    t = lim
                s = raw != t
                sat[i] = s
                winding = s and ((raw > lim and err[i] < 0) or (raw < -lim and err[i] > 0))
                if not winding:
                    integral[i] = newint[i]
                tau[i] = t
        # --- RK4 (prototype.VirtualPrototype.step); g_j = (dt/2) k_j
        for j in range(n):
            x_prev[j] = x[j]
            xs[j] = x[j]
        _stage(xs, tau, a, bc, pc, g1, tn)
        for i in range(m):
            tens[i] = tn[i] * ea
        for j in range(n):
            xs[j] = x[j] + g1[j]
        _stage(xs, tau, a, bc, pc, g2, tn)
        for j in range(n):
            xs[j] = x[j] + g2[j]
        _stage(xs, tau, a, bc, pc, g3, tn)
        for j in range(n):
            xs[j] = (x[j] + g3[j]) + g3[j]
        _stage(xs, tau, a, bc, pc, g4, tn)
        for j in range(n):
            s23 = g2[j] + g3[j]
            x[j] = x[j] + (((g1[j] + g4[j]) + s23) + s23) * third
        norm[0] += 1
        if norm[0] >= 64:
            qn = math.sqrt(x[3] * x[3] + x[4] * x[4] + x[5] * x[5] + x[6] * x[6])
            for j in range(3, 7):
                x[j] = x[j] / qn
            norm[0] = 0
        ptime[0] += dt
        # --- statistics and the monitor's trigger (experiment._run_steps)
        lo = tens[0]
        hi = tens[0]
        for i in range(1, m):
            if tens[i] < lo:
                lo = tens[i]
            if tens[i] > hi:
                hi = tens[i]
        if lo < t_lo:
            t_lo = lo
        if hi > t_hi:
            t_hi = hi
        if moving:
            ss = 0.0
            for i in range(m):
                ss += err[i] * err[i]
            sum_sq += ss
            n_err += m
            if emax > err_max:
                err_max = emax
        if monitored and (lo < t_min or hi > t_max or emax > err_limit or counting or not emax == emax):
            event = EVENT_MONITOR
            break
        if log_on and k % n_log == 0:
            for j in range(n):
                log_x[logged, j] = x_prev[j]
            for i in range(m):
                log_tens[logged, i] = tens[i]
                log_tau[logged, i] = tau[i]
            log_k[logged] = k
            logged += 1
        done += 1
        if n_coll > 0 and k % n_coll == 0:
            # the pose the monitor checks (prototype.VirtualPrototype.pose_of): P = c − R c_p, unit q
            qn = math.sqrt(x[3] * x[3] + x[4] * x[4] + x[5] * x[5] + x[6] * x[6])
            qx, qy, qz, qw = x[3] / qn, x[4] / qn, x[5] / qn, x[6] / qn
            xx, yy, zz = qx * qx, qy * qy, qz * qz
            xy, xz, yz = qx * qy, qx * qz, qy * qz
            wx, wy, wz = qw * qx, qw * qy, qw * qz
            px, py, pz = pc[34], pc[35], pc[36]
            chk_x[checked, 0] = x[0] - ((1 - 2 * (yy + zz)) * px + 2 * (xy - wz) * py + 2 * (xz + wy) * pz)
            chk_x[checked, 1] = x[1] - (2 * (xy + wz) * px + (1 - 2 * (xx + zz)) * py + 2 * (yz - wx) * pz)
            chk_x[checked, 2] = x[2] - (2 * (xz - wy) * px + 2 * (yz + wx) * py + (1 - 2 * (xx + yy)) * pz)
            chk_x[checked, 3] = qx
            chk_x[checked, 4] = qy
            chk_x[checked, 5] = qz
            chk_x[checked, 6] = qw
            chk_k[checked] = k + 1
            checked += 1
            if checked >= chk_room:
                break
        if logged >= log_room:
            break
    stats[0], stats[1], stats[2], stats[3], stats[4] = sum_sq, n_err, err_max, t_lo, t_hi
    return done, event, logged, checked, emax


_stage: Callable[..., None] = _stage_py
_kernel: Callable[..., tuple[int, int, int, int, float]] | None = None


def kernel() -> Callable[..., tuple[int, int, int, int, float]]:
    """The compiled :func:`_run_block_py` (compiled, or loaded from numba's cache, at the first call)."""
    global _kernel, _stage, compile_seconds
    if _kernel is None:
        if not AVAILABLE:
            raise RuntimeError("the numba step is not available (numba not installed, or CDPR_SIM_JIT=0)")
        import numba
        t0 = time.perf_counter()
        _stage = numba.njit(cache=True, nogil=True, inline="always")(_stage_py)
        _kernel = numba.njit(cache=True, nogil=True)(_run_block_py)
        _exercise(_kernel)
        compile_seconds = time.perf_counter() - t0
    return _kernel


def _exercise(fn: Callable[..., Any]) -> None:
    """One block of every signature on a tiny 2-cable system (numba compiles at the first call)."""
    m, n = 2, 17
    x = np.zeros(n)
    x[6] = 1.0
    x[13:15] = 1.0
    i64 = np.int64
    fn(x, np.zeros((1, 3 * m)), 0, 0, 0, 2, np.zeros(m), np.zeros(8), np.ones((m, 3)), np.zeros((m, 3)),
       np.ones(37), np.zeros(1, dtype=i64), np.zeros(1), np.array([0.0, 1e9, 1e9]),
       np.array([1, 1, 0, 1, 1, 4, 1, 4], dtype=i64), np.zeros(5), np.zeros((4, n)), np.zeros((4, m)),
       np.zeros((4, m)), np.zeros(4, dtype=i64), np.zeros(n), np.zeros(m), np.zeros(m), np.zeros(m),
       np.zeros(m, dtype=np.bool_), np.zeros((7, n)), np.zeros((4, 7)), np.zeros(4, dtype=i64))


def warm_up() -> float:
    """Compile (or load from numba's cache) the step kernel now when numba is the default; seconds (0 otherwise)."""
    if _default != "numba":
        return 0.0
    t0 = time.perf_counter()
    kernel()
    return time.perf_counter() - t0


def prototype_constants(proto: Any) -> tuple[Array, Array, Array]:
    """``(a (m, 3), b' (m, 3), pc (37,))`` of a point-exit :class:`~.prototype.VirtualPrototype`
    (the constants of :func:`_stage_py`)."""
    p = proto.params
    g = 0.5 * p.dt
    inertia = np.asarray(proto._inertia, dtype=np.float64)
    diag = np.diag(inertia)
    pc = np.concatenate([
        [g, proto._ginv_mass, proto._ggravity, proto._gquat, proto._damp / proto._ea, proto._ea,
         g * proto._ea * proto._inv_mr, g * proto._inv_mr / p.drum_radius, g * proto._br_over_mr,
         1.0 if proto._diagonal_inertia else 0.0],
        inertia.ravel(), np.asarray(proto._ginertia_inv_t), diag, np.asarray(proto._ginertia_diag_inv),
        np.asarray(proto._com, dtype=np.float64)])
    # writable copies: numba compiles a separate signature for read-only arrays
    return (np.array(proto._a, dtype=np.float64, order="C"), np.array(proto._bc, dtype=np.float64, order="C"),
            np.array(pc, dtype=np.float64, order="C"))


def pid_gains(pid: Any) -> Array:
    """``[1, −(kp + ki dt), −kd, kp + ki dt, kd, −ki, dt, τ_max]`` of a :class:`~.pid.CablePid`."""
    kp, ki, kd = float(pid.gains.kp), float(pid.gains.ki), float(pid.gains.kd)
    dt = pid.dt
    return np.array([1.0, -(kp + ki * dt), -kd, kp + ki * dt, kd, -ki, dt, pid.torque_limit])
