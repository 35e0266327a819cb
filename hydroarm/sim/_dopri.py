"""Compiled error-controlled plant integration: embedded Runge–Kutta pairs over one command hold.

:func:`hold` advances the plant state over one control period ``T`` with the valve command held,
restarting the method at the period's start (the command, hence the right-hand side, jumps
there) and ending exactly at ``T``. The right-hand side is the RK4 path's
:func:`hydroarm.sim._rk4.derivative` (actuator kernel + compiled rigid body), so both integrators
integrate the same equations.

Methods (tableaux as :data:`TABLEAUX`, the step propagated with the higher-order solution):

- ``"dopri5"``: Dormand & Prince (1980) 5(4), 7 stages, first-same-as-last (FSAL), 6 new
  evaluations per step;
- ``"bs3"``: Bogacki & Shampine (1989) 3(2), 4 stages, FSAL, 3 new evaluations per step;
- ``"dop853"``: Dormand & Prince's 8(5,3) (Hairer, Nørsett & Wanner, *Solving ODEs I*, Sec.
  II.10), 12 stages, the error of order 7 from its 5th- and 3rd-order estimates combined as in
  Hairer's DOP853 code (coefficients as in scipy's DOP853);
- ``"vern7"``: Verner's "most efficient" 7(6) pair, 10 stages, error estimate of order 6.

Every tableau carries one more row, f(x_new) (the next step's first stage). Where the error
estimate does not use it (DOP853, Verner 7(6)) it is evaluated only after an accepted step that
does not end the hold: the command jumps at the hold's end, so f(x_new) under the old command
would be thrown away. A hold that is one step then costs 1 + (stages − 1) evaluations: 12 for
DOP853, 10 for Verner 7(6) (f(x) under the new command is the first stage).

Error norm and step control follow Hairer, Nørsett & Wanner, *Solving ODEs I*, Sec. II.4:
err = RMS_j (e_j / (atol_j + rtol·max(|x_j|, |x_new_j|))) (DOP853: ‖e5‖² / sqrt(‖e5‖² + 0.01
‖e3‖²) in the same scaled norm), a step is accepted when err ≤ 1, and
the next step is h·clip(0.9·err^(−α)·err_prev^(β), 0.2, 10) (the PI controller of Gustafsson,
Hairer's DOPRI5 code: β = 0.04, α = 1/k − 0.75 β, k = order of the error estimate + 1; β = 0 is
the elementary controller); after a rejection the step may not grow.

End stops: the stop torque is not smooth where a joint meets its stop (the contact spring and
damper switch on) nor, with ``turns``, where it turns round inside it (the damper acts only while
pressing in: a kink at q̇ = 0). With ``events`` on, a step whose end state has a joint on the other side of a
stop than its start (or, with ``turns``, a joint inside a stop whose q̇ changes sign) is
rejected and retried to end just before the crossing (secant estimate of
the crossing time from the gap at both ends, repeated until it holds); the crossing is accepted
inside a step once it lies within ``EVENT_RESOLUTION`` [s] of the step's start or end. Once a
step has ended that close before the crossing, the next step's first stage is evaluated just
past it, so that step integrates the contact side only, and it resumes at the size the error
control had reached before the crossing. Cavitation and relief onsets are C¹ in the actuator kernel and left to the
error control.

``stats`` (float64, :data:`N_STATS`) accumulates across calls: indices ``S_*`` below.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hydroarm.sim._rigid import N_WS
from hydroarm.sim._rk4 import derivative

__all__ = ["EVENT_RESOLUTION", "N_STATS", "TABLEAUX", "hold", "one_step"]

# --- stats layout -----------------------------------------------------------------------------
S_ACCEPTED = 0  # accepted steps
S_REJECTED = 1  # steps rejected by the error test
S_EVENT = 2  # steps rejected because they crossed an end stop
S_RHS = 3  # right-hand-side evaluations
S_HMIN = 4  # smallest accepted step [s] (inf before any)
S_HMAX = 5  # largest accepted step [s]
S_HNEXT = 6  # the step proposed for the next hold [s] (0: none yet)
S_HOLDS = 7  # holds integrated
S_FORCED = 8  # steps accepted at the smallest allowed step despite err > 1
S_ERR_PREV = 9  # the PI controller's memory: the last accepted step's error norm (0: none yet)
N_STATS = 10

#: Time resolution of a stop crossing inside a step [s]: the stop's damper force jumps by
#: c·q̇ ≈ 300 N·m at contact, so misplacing the contact by this much errs by ≈ 1e-9 rad/s.
EVENT_RESOLUTION = 1e-11
#: A step that would leave less than this fraction of itself before the hold's end is stretched
#: to the end (the error test still applies).
STRETCH = 0.1
#: Smallest step the controller may take [s]; a step that fails there is accepted and counted.
H_FLOOR = 1e-10
#: Steps allowed in one hold before the kernel gives up (returns -1).
MAX_STEPS_PER_HOLD = 200_000


def _tableau(c, a, b, e, error_order, e_low=None):
    s = len(b)
    A = np.zeros((s + 1, s + 1))
    for i, row in enumerate(a):
        A[i, : len(row)] = row
    A[s, :s] = b  # first same as last: the last stage is f(x_new)
    E = np.array([e] if e_low is None else [e, e_low], float)
    return (np.array(list(c) + [1.0], float), A, np.array(list(b) + [0.0], float), E, float(error_order))


# Dormand–Prince 8(5,3) as in Hairer's DOP853 (and scipy.integrate.DOP853): nodes, the 12
# stages' coefficients, the 8th-order weights and the 5th- and 3rd-order error weights (13: the
# last multiplies f(x_new)).
_DOP853_C = [
    0.0, 0.05260015195876773, 0.0789002279381516, 0.1183503419072274, 0.2816496580927726, 0.3333333333333333,
    0.25, 0.3076923076923077, 0.6512820512820513, 0.6, 0.8571428571428571, 1.0
]
_DOP853_A = [
    [],
    [0.05260015195876773],
    [0.0197250569845379, 0.0591751709536137],
    [0.02958758547680685, 0.0, 0.08876275643042054],
    [0.2413651341592667, 0.0, -0.8845494793282861, 0.924834003261792],
    [0.037037037037037035, 0.0, 0.0, 0.17082860872947386, 0.12546768756682242],
    [0.037109375, 0.0, 0.0, 0.17025221101954405, 0.06021653898045596, -0.017578125],
    [0.03709200011850479, 0.0, 0.0, 0.17038392571223998, 0.10726203044637328, -0.015319437748624402,
     0.008273789163814023],
    [0.6241109587160757, 0.0, 0.0, -3.3608926294469414, -0.868219346841726, 27.59209969944671,
     20.154067550477894, -43.48988418106996],
    [0.47766253643826434, 0.0, 0.0, -2.4881146199716677, -0.590290826836843, 21.230051448181193,
     15.279233632882423, -33.28821096898486, -0.020331201708508627],
    [-0.9371424300859873, 0.0, 0.0, 5.186372428844064, 1.0914373489967295, -8.149787010746927,
     -18.52006565999696, 22.739487099350505, 2.4936055526796523, -3.0467644718982196],
    [2.273310147516538, 0.0, 0.0, -10.53449546673725, -2.0008720582248625, -17.9589318631188, 27.94888452941996,
     -2.8589982771350235, -8.87285693353063, 12.360567175794303, 0.6433927460157636],
]
_DOP853_B = [
    0.054293734116568765, 0.0, 0.0, 0.0, 0.0, 4.450312892752409, 1.8915178993145003, -5.801203960010585,
    0.3111643669578199, -0.1521609496625161, 0.20136540080403034, 0.04471061572777259
]
_DOP853_E5 = [
    0.01312004499419488, 0.0, 0.0, 0.0, 0.0, -1.2251564463762044, -0.4957589496572502, 1.6643771824549864,
    -0.35032884874997366, 0.3341791187130175, 0.08192320648511571, -0.022355307863886294, 0.0
]
_DOP853_E3 = [
    -0.18980075407240762, 0.0, 0.0, 0.0, 0.0, 4.450312892752409, 1.8915178993145003, -5.801203960010585,
    -0.4226823213237919, -0.1521609496625161, 0.20136540080403034, 0.02265179219836082, 0.0
]
# Verner's "most efficient" 7(6) pair (RKV76.IIa, J. H. Verner, Numer. Algorithms 53 (2010) 383–396;
# coefficients from his published table): 10 stages, the 7th-order weights b on stages 1–9, the
# 6th-order weights d on stages 1–7 and 10; not first-same-as-last.
_V76_C = [0.0, 0.005, 0.1088888888888888888888888888888888888889, 0.1633333333333333333333333333333333333333,
          0.4555, 0.6095094489978381317087004421486024949638, 0.884, 0.925, 1.0, 1.0]
_V76_A = [
    [],
    [0.005],
    [-1.076790123456790123456790123456790123457, 1.185679012345679012345679012345679012346],
    [0.04083333333333333333333333333333333333333, 0.0, 0.1225],
    [0.6389139236255726780508121615993336109954, 0.0, -2.455672638223656809662640566430653894211,
     2.272258714598084131611828404831320283215],
    [-2.661577375018757131119259297861818119279, 0.0, 10.80451388645613769565396655365532838482,
     -8.353914657396199411968048547819291691541, 0.8204875949566569791420417341743839209619],
    [6.067741434696770992718360183877276714679, 0.0, -24.71127363591108579734203485290746001803,
     20.42751793078889394045773111748346612697, -1.906157978816647150624096784352757010879,
     1.006172249242068014790040335899474187268],
    [12.05467007625320299509109452892778311648, 0.0, -49.75478495046898932807257615331444758322,
     41.14288863860467663259698416710157354209, -4.461760149974004185641911603484815375051,
     2.042334822239174959821717077708608543738, -0.09834843665406107379530801693870224403537],
    [10.13814652288180787641845141981689030769, 0.0, -42.64113603171750214622846006736635730625,
     35.76384003992257007135021178023160054034, -4.348022840392907653340370296908245943710,
     2.009862268377035895441943593011827554771, 0.3487490460338272405953822853053145879140,
     -0.2714390051048312842371587140910297407572],
    [-45.03007203429867712435322405073769635151, 0.0, 187.3272437654588840752418206154201997384,
     -154.0288236935018690596728621034510402582, 18.56465306347536233859492332958439136765,
     -7.141809679295078854925420496823551192821, 1.308808578161378625114762706007696696508, 0.0, 0.0],
]
_V76_B = [0.04715561848627222170431765108838175679569, 0.0, 0.0, 0.2575056429843415189596436101037687580986,
          0.2621665397741262047713863095764527711129, 0.1521609265673855740323133199165117535523,
          0.4939969170032484246907175893227876844296, -0.2943031171403250441557244744092703429139,
          0.08131747232495109999734599440136761892478, 0.0]
_V76_D = [0.04460860660634117628731817597479197781432, 0.0, 0.0, 0.2671640378571372680509102260943837899738,
          0.2201018300177293019979715776650753096323, 0.2188431703143156830983120833512893824578,
          0.2289871705411202883378173889763552365362, 0.0, 0.0, 0.02029518466335628222767054793810430358554]
#: (c, A, b, E, order of the error estimate): c and A include the FSAL stage; the rows of E give
#: the error estimates h Σ e_i k_i over all s + 1 stages (two rows: DOP853's 5th and 3rd order).
TABLEAUX = {
    "dopri5": _tableau(
        [0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0],
        [[], [1 / 5], [3 / 40, 9 / 40], [44 / 45, -56 / 15, 32 / 9],
         [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729],
         [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656]],
        [35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84],
        [-71 / 57600, 0.0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40],
        4),
    "bs3": _tableau(
        [0.0, 1 / 2, 3 / 4],
        [[], [1 / 2], [0.0, 3 / 4]],
        [2 / 9, 1 / 3, 4 / 9],
        [5 / 72, -1 / 12, -1 / 9, 1 / 8],
        2),
    "dop853": _tableau(_DOP853_C, _DOP853_A, _DOP853_B, _DOP853_E5, 7, _DOP853_E3),
    "vern7": _tableau(_V76_C, _V76_A, _V76_B, [b - d for b, d in zip(_V76_B, _V76_D, strict=True)] + [0.0], 6),
}


@njit(cache=True)
def _step(x, u, h, A, E, K, xn, err, last, prm, fric, spool, body, qs, vs, tau, dh, qdd, ws):
    """One embedded RK step from x (K[0] = f(x) given): xn ← x(t + h), err[r] ← h Σ E[r, i] k_i
    for each row r of E, and K[s] ← f(xn) if ``last`` (else K[s] is left as it was: the caller
    evaluates it only if it needs it)."""
    ns = K.shape[0]
    m = x.size
    for s in range(1, ns):
        for j in range(m):
            acc = 0.0
            for r in range(s):
                acc += A[s, r] * K[r, j]
            xn[j] = x[j] + h * acc
        if s < ns - 1 or last:
            derivative(xn, u, prm, fric, spool, body, K[s], qs, vs, tau, dh, qdd, ws)
    ne = ns if last else ns - 1
    for q in range(E.shape[0]):
        for j in range(m):
            acc = 0.0
            for r in range(ne):
                acc += E[q, r] * K[r, j]
            err[q, j] = h * acc


@njit(cache=True)
def _norm(x, xn, err, atol, rtol):
    acc = 0.0
    acc3 = 0.0
    for j in range(x.size):
        a = abs(x[j])
        b = abs(xn[j])
        sc = atol[j] + rtol * (a if a > b else b)
        r = err[0, j] / sc
        acc += r * r
        if err.shape[0] > 1:
            r3 = err[1, j] / sc
            acc3 += r3 * r3
    if err.shape[0] > 1:  # DOP853: the 5th-order estimate corrected by the 3rd-order one
        if acc == 0.0:
            return 0.0
        return acc / math.sqrt((acc + 0.01 * acc3) * x.size)
    return math.sqrt(acc / x.size)


@njit(cache=True)
def _crossing(x, xn, limits, turns):
    """Fraction θ ∈ (0, 1] of the step at which a joint first meets or leaves a stop, or turns
    round inside it if ``turns`` (secant on the gap, or on q̇ while inside at both ends), or -1.0
    if none. limits = [q_min (3), q_max (3)]."""
    theta = -1.0
    for i in range(3):
        for side in range(2):
            if side == 0:
                g0 = x[i] - limits[i]
                g1 = xn[i] - limits[i]
            else:
                g0 = limits[3 + i] - x[i]
                g1 = limits[3 + i] - xn[i]
            th = -1.0
            if (g0 < 0.0) != (g1 < 0.0):
                th = g0 / (g0 - g1)
            elif turns and g0 < 0.0 and (x[3 + i] < 0.0) != (xn[3 + i] < 0.0):
                # inside the stop the damper acts only while pressing in: a kink at q̇ = 0
                th = x[3 + i] / (x[3 + i] - xn[3 + i])
            if th >= 0.0 and (theta < 0.0 or th < theta):
                theta = th
    return theta


@njit(cache=True)
def _crossing_within(x, dx, dt, limits):
    """True if a joint crosses a stop within dt [s] at the velocity dx[0:3]."""
    for i in range(3):
        q1 = x[i] + dt * dx[i]
        if ((x[i] < limits[i]) != (q1 < limits[i])) or ((x[i] > limits[3 + i]) != (q1 > limits[3 + i])):
            return True
    return False


@njit(cache=True)
def hold(x, u, T, prm, fric, spool, body, A, E, error_order, beta, atol, rtol, h_max, limits, events, turns,
         stats, trace):
    """x ← x(T) under the held command u [V]; returns the rows written to ``trace``, or -1 if
    the hold needed more than MAX_STEPS_PER_HOLD steps (x is then the state reached).

    ``trace`` (n, 3) receives (time into the hold at the step's end [s], step [s], kind: 0
    accepted, 1 rejected by the error test, 2 rejected at a stop crossing) while it has rows.
    """
    m = x.size
    ns = A.shape[0]
    K = np.empty((ns, m))
    xn = np.empty(m)
    err = np.empty((E.shape[0], m))
    qs = np.empty(3)
    vs = np.empty(3)
    tau = np.empty(3)
    qdd = np.empty(3)
    dh = np.empty(m - 6)
    ws = np.zeros(N_WS)
    alpha = 1.0 / (error_order + 1.0) - 0.75 * beta
    # f(x_new) is needed within a step only if the error estimate uses it (DOPRI5, BS3); else
    # (DOP853) it is evaluated after an accepted step only if another step of the hold follows
    last = False
    for q in range(E.shape[0]):
        if E[q, ns - 1] != 0.0:
            last = True
    derivative(x, u, prm, fric, spool, body, K[0], qs, vs, tau, dh, qdd, ws)
    stats[S_RHS] += 1.0
    stats[S_HOLDS] += 1.0
    h = stats[S_HNEXT]
    if h <= 0.0 or h > h_max:
        h = h_max
    t = 0.0
    # the PI memory runs on across holds (a stats array of the older size 9 restarts it at 1e-4)
    err_prev = stats[S_ERR_PREV] if stats.size > S_ERR_PREV else 0.0
    if err_prev <= 0.0:
        err_prev = 1e-4
    rejected = False
    h_resume = 0.0  # the step planned before a stop crossing cut it short
    rows = 0
    n_steps = 0
    h_next = h
    while T - t > 1e-12 * T:
        n_steps += 1
        if n_steps > MAX_STEPS_PER_HOLD:
            return -1
        h_plan = h
        if t + h > T or (T - (t + h) < STRETCH * h and h_resume == 0.0):  # end on T (stretched by
            h = T - t  # at most STRETCH, unless the step was cut to meet a stop crossing)
        _step(x, u, h, A, E, K, xn, err, last, prm, fric, spool, body, qs, vs, tau, dh, qdd, ws)
        stats[S_RHS] += ns - 1 if last else ns - 2
        e = _norm(x, xn, err, atol, rtol)
        kind = 0
        if events:
            th = _crossing(x, xn, limits, turns)
            if th >= 0.0 and th * h > EVENT_RESOLUTION and (1.0 - th) * h > EVENT_RESOLUTION:
                kind = 2
        if kind == 0 and not (e <= 1.0) and h > H_FLOOR:
            kind = 1
        if rows < trace.shape[0]:
            trace[rows, 0] = t + h
            trace[rows, 1] = h
            trace[rows, 2] = kind
            rows += 1
        if kind == 2:  # end just before the crossing
            stats[S_EVENT] += 1.0
            if h_plan > h_resume:
                h_resume = h_plan
            h = th * h - 0.5 * EVENT_RESOLUTION
            continue
        if kind == 1:
            stats[S_REJECTED] += 1.0
            fac = 0.9 * e ** (-1.0 / (error_order + 1.0)) if math.isfinite(e) else 0.2
            h *= max(0.2, min(1.0, fac))
            if h < H_FLOOR:
                h = H_FLOOR
            rejected = True
            continue
        if not (e <= 1.0):
            stats[S_FORCED] += 1.0
        # accepted
        t += h
        for j in range(m):
            x[j] = xn[j]
        if last:
            for j in range(m):
                K[0, j] = K[ns - 1, j]
        elif T - t > 1e-12 * T:  # the next step in this hold starts from f(x)
            derivative(x, u, prm, fric, spool, body, K[0], qs, vs, tau, dh, qdd, ws)
            stats[S_RHS] += 1.0
        if h_resume > 0.0 and _crossing_within(x, K[0], EVENT_RESOLUTION, limits):
            # just before a stop crossing: the next step's first stage is taken just past it, so
            # that the step integrates the contact side only (the contact moves by < resolution)
            for j in range(m):
                xn[j] = x[j] + EVENT_RESOLUTION * K[0, j]
            derivative(xn, u, prm, fric, spool, body, K[0], qs, vs, tau, dh, qdd, ws)
            stats[S_RHS] += 1.0
        stats[S_ACCEPTED] += 1.0
        if h < stats[S_HMIN]:
            stats[S_HMIN] = h
        if h > stats[S_HMAX]:
            stats[S_HMAX] = h
        ee = e if e > 1e-10 else 1e-10
        fac = 0.9 * ee ** (-alpha) * err_prev ** beta
        fac = max(0.2, min(1.0 if rejected else 10.0, fac))
        err_prev = ee if ee > 1e-4 else 1e-4
        rejected = False
        h_new = h * fac
        if h < h_plan and h_new < h_plan:  # a step shortened to meet T says little about the next
            h_new = h_plan
        if h_resume > 0.0:  # past a crossing: resume the step the error control had reached
            if h_new < h_resume:
                h_new = h_resume
            h_resume = 0.0
        if h_new > h_max:
            h_new = h_max
        h = h_new
        h_next = h
    stats[S_HNEXT] = h_next
    if stats.size > S_ERR_PREV:
        stats[S_ERR_PREV] = err_prev
    return rows


@njit(cache=True)
def one_step(x, u, h, prm, fric, spool, body, A, E, xn, err):
    """One step of the pair from x with step h: xn ← the propagated solution, err (rows of E,
    n) ← the embedded error estimates (for checks of the tableau)."""
    m = x.size
    K = np.empty((A.shape[0], m))
    qs = np.empty(3)
    vs = np.empty(3)
    tau = np.empty(3)
    qdd = np.empty(3)
    dh = np.empty(m - 6)
    ws = np.zeros(N_WS)
    derivative(x, u, prm, fric, spool, body, K[0], qs, vs, tau, dh, qdd, ws)
    _step(x, u, h, A, E, K, xn, err, True, prm, fric, spool, body, qs, vs, tau, dh, qdd, ws)


@njit(cache=True)
def fixed_steps(x, u, h, n, prm, fric, spool, body, A, E):
    """x ← x after ``n`` steps of h with the pair's propagated solution, no error control (for
    order-of-convergence checks)."""
    m = x.size
    xn = np.empty(m)
    err = np.empty((E.shape[0], m))
    for _ in range(n):
        one_step(x, u, h, prm, fric, spool, body, A, E, xn, err)
        for j in range(m):
            x[j] = xn[j]
