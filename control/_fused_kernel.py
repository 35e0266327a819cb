"""Compiled whole-sample updates of BSMC, FBSMC and AFBSMC (private; Eq. 17–29, 35, Sec. 3.3).

One numba call per sample runs everything a controller computes after the rigid-body model
(M, C, G from Pinocchio): FLS 1 on (e, ė), the disturbance observer (corrected variant, see
:mod:`hydroarm.control.observer`), FLS 2 on d̂, Eq. 35, and the BSMC law of
:func:`hydroarm.control._bsmc_kernel.bsmc_step`, and writes the sample's record. Composing the
same compiled pieces the Python classes use (``evaluate_bank`` through ``fls_eval``, ``model_terms``,
``joint_torques``, ``_step_corrected``, ``bsmc_step``) in one call removes the interpreter work
between them (about three quarters of an AFBSMC update otherwise); the tests compare each
controller against an independent composition of FLS 1, FLS 2, the observer and the law.

All mutable arrays live in one ``work`` array (each block a row range; one argument instead of
four, as numba's dispatch costs about as much per argument as the whole FLS 2): ``W_STATE`` the
BSMC state and ``W_OUT`` its outputs (:mod:`hydroarm.control._bsmc_kernel`), ``W_REC`` the
record, ``W_OBS`` the observer. ``cfg``: ``C_ETA_RATIO`` η/K1, ``C_FF`` the d̂ feed-forward
factor, ``C_ALPHA`` the observer gain α [kg·m²/s], ``C_EXACT`` 1.0 for the exact discretisation.

``rec`` rows (each shape (3,)): ``R_U`` U [V], ``R_S1`` s1, ``R_S2`` s2, ``R_X3D`` x3d,
``R_K1`` K1 to log, ``R_KM`` Km, ``R_DHAT`` d̂, ``R_SAT`` 1.0 where saturated.

``obs`` rows: ``B_DHAT`` d̂, ``B_QD`` q̇ of the previous sample, ``B_N`` C q̇ + G of the previous
sample, ``B_TAU`` the joint torque J_a x3 of the previous sample, ``B_M``…``B_M + 2`` M of the
previous sample, ``B_FLAG`` (entry 0) 1.0 once the observer has started.
"""

from __future__ import annotations

import numpy as np
from hydroarm.control._bsmc_kernel import (
    BAD_INPUT,
    N_OUT,
    N_STATE,
    O_S1,
    O_S2,
    O_SAT,
    O_U,
    O_X3D,
    OK,
    S_DT,
    bsmc_step,
    finite,
    joint_torques,
    model_terms,
)
from hydroarm.control._fuzzy_kernel import fls_eval
from hydroarm.control.interface import RECORD_ROWS
from hydroarm.control.observer import _step_corrected
from numba import njit

from hydroarm._layout import layout

R_U, R_S1, R_S2, R_X3D, R_K1, R_KM, R_DHAT, R_SAT = (RECORD_ROWS.index(name) for name in (
    "u", "s1", "s2", "x3d", "K1", "Km", "d_hat", "saturated"))
N_REC = len(RECORD_ROWS)
#: Rows of the observer block ``obs``.
OBS = layout(("DHAT", 1), ("QD", 1), ("N", 1), ("TAU", 1), ("M", 3), ("FLAG", 1))
B_DHAT, B_QD, B_N, B_TAU, B_M, B_FLAG = OBS["DHAT"], OBS["QD"], OBS["N"], OBS["TAU"], OBS["M"], OBS["FLAG"]
N_OBS = OBS.size
BAD_OBSERVER = 3
#: Row blocks of ``work``: the BSMC state and outputs, the record, the observer.
WORK = layout(("STATE", N_STATE), ("OUT", N_OUT), ("REC", N_REC), ("OBS", N_OBS))
W_STATE, W_OUT, W_REC, W_OBS = WORK["STATE"], WORK["OUT"], WORK["REC"], WORK["OBS"]
N_WORK = WORK.size
#: Entries of ``cfg``.
CFG = layout(("ETA_RATIO", 1), ("FF", 1), ("ALPHA", 1), ("EXACT", 1))
C_ETA_RATIO, C_FF, C_ALPHA, C_EXACT = CFG["ETA_RATIO"], CFG["FF"], CFG["ALPHA"], CFG["EXACT"]
N_CFG = CFG.size


@njit(cache=True)
def _finite_inputs(q, qd, p, q_d, qd_d, qdd_d):
    return finite(q) and finite(qd) and finite(p) and finite(q_d) and finite(qd_d) and finite(qdd_d)


@njit(cache=True)
def _record(out, K1, Km, d_hat, rec):
    for i in range(3):
        rec[R_U, i] = out[O_U, i]
        rec[R_S1, i] = out[O_S1, i]
        rec[R_S2, i] = out[O_S2, i]
        rec[R_X3D, i] = out[O_X3D, i]
        rec[R_K1, i] = K1[i]
        rec[R_KM, i] = Km[i]
        rec[R_DHAT, i] = d_hat[i]
        rec[R_SAT, i] = out[O_SAT, i]


@njit(cache=True)
def bsmc_record_step(q, qd, p, q_d, qd_d, qdd_d, M, C, G, K1, eta, gains, scal, prm, work):
    """BSMC with fixed gains: :func:`bsmc_step`, then the record (Km = d̂ = 0)."""
    state, out, rec = work[W_STATE:W_STATE + N_STATE], work[W_OUT:W_OUT + N_OUT], work[W_REC:W_REC + N_REC]
    z = np.zeros(3)
    status = bsmc_step(q, qd, p, q_d, qd_d, qdd_d, M, C, G, K1, eta, z, gains, scal, prm, state, out)
    if status == OK:
        _record(out, K1, z, z, rec)
    return status


@njit(cache=True)
def fbsmc_step(q, qd, p, q_d, qd_d, qdd_d, M, C, G, fa, ha, cfg, gains, scal, prm, work):
    """FBSMC: K1 = FLS1(e, ė) (Table 1, packed in ``fa, ha``), η = eta_ratio·K1, then BSMC
    (Eq. 17–29)."""
    if not _finite_inputs(q, qd, p, q_d, qd_d, qdd_d):
        return BAD_INPUT
    state, out, rec = work[W_STATE:W_STATE + N_STATE], work[W_OUT:W_OUT + N_OUT], work[W_REC:W_REC + N_REC]
    K1 = fls_eval(q - q_d, qd - qd_d, fa, ha)
    z = np.zeros(3)
    status = bsmc_step(q, qd, p, q_d, qd_d, qdd_d, M, C, G, K1, cfg[C_ETA_RATIO] * K1, z, gains, scal, prm, state, out)
    if status == OK:
        _record(out, K1, z, z, rec)
    return status


@njit(cache=True)
def afbsmc_step(q, qd, p, q_d, qd_d, qdd_d, M, C, G,
                fa, ha, fb, hb, cfg, gains, scal, prm, work):
    """AFBSMC: FLS 1, the observer fed the mean joint torque of the period, FLS 2 on d̂
    , K1* = K1 + Km (Eq. 35), η = eta_ratio·K1*, d_ff = ff·d̂,
    then BSMC. ``fa, ha``: FLS 1 packed (:func:`pack_fls`), ``fb, hb``: FLS 2. The observer's
    state in ``obs`` changes only when the whole sample succeeds."""
    if not _finite_inputs(q, qd, p, q_d, qd_d, qdd_d):
        return BAD_INPUT
    state, out, rec = work[W_STATE:W_STATE + N_STATE], work[W_OUT:W_OUT + N_OUT], work[W_REC:W_REC + N_REC]
    obs = work[W_OBS:W_OBS + N_OBS]
    K1 = fls_eval(q - q_d, qd - qd_d, fa, ha)
    Ms = np.empty((3, 3))
    n = np.empty(3)
    model_terms(M, C, G, qd, Ms, n)
    tau = np.empty(3)
    joint_torques(q, p, prm, tau)
    d_hat = np.zeros(3)
    started = obs[B_FLAG, 0] != 0.0
    if started:
        for i in range(3):
            d_hat[i] = obs[B_DHAT, i]
        tau_mean = 0.5 * (obs[B_TAU] + tau)
        _step_corrected(obs[B_M:B_M + 3], Ms, obs[B_N], n, tau_mean, obs[B_QD], qd, d_hat,
                        cfg[C_ALPHA], scal[S_DT], cfg[C_EXACT] != 0.0)
        if not finite(d_hat):
            return BAD_OBSERVER
    Km = fls_eval(d_hat, d_hat, fb, hb)
    K1s = K1 + Km  # Eq. 35
    status = bsmc_step(q, qd, p, q_d, qd_d, qdd_d, M, C, G, K1s, cfg[C_ETA_RATIO] * K1s, cfg[C_FF] * d_hat, gains,
                       scal, prm, state, out)
    if status != OK:
        return status
    for i in range(3):
        obs[B_DHAT, i] = d_hat[i]
        obs[B_QD, i] = qd[i]
        obs[B_N, i] = n[i]
        obs[B_TAU, i] = tau[i]
        for j in range(3):
            obs[B_M + i, j] = Ms[i, j]
    obs[B_FLAG, 0] = 1.0
    _record(out, K1, Km, d_hat, rec)
    return OK
