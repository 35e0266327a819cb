"""The kernels' packed-array layouts (hydroarm._layout): every offset constant a kernel module
compiles in is its layout's, and no two blocks share an entry.

Catches: an offset kept by hand that collides with another block (say a new diagnostic row
``W_DIAG = 20`` on top of the observer, or ``I_NEW = 5`` on the dead volume V01), a constant
renumbered without its layout, a size constant (``N_WORK``, ``NA``) that no longer covers the
blocks, a plant that packs its ``fric`` array other than the RK4 kernel reads it, and a layout
change the numba cache would not notice (the layout module is in its key).
"""

from __future__ import annotations

import types

import pytest

from hydroarm import _jit_cache
from hydroarm._layout import Layout, check_constants, layout


def _layouts():
    from hydroarm.actuators import kernel
    from hydroarm.control import _bsmc_kernel, _fused_kernel

    from hydroarm.sim import _rigid, _rk4

    return [
        (kernel, kernel.ACTUATOR, "I_", "NA"),
        (kernel, kernel.GLOBAL, "G_", "N_PARAMS"),
        (_bsmc_kernel, _bsmc_kernel.GAINS, "G_", "N_GAINS"),
        (_bsmc_kernel, _bsmc_kernel.SCAL, "S_", "N_SCAL"),
        (_bsmc_kernel, _bsmc_kernel.STATE, "X_", "N_STATE"),
        (_bsmc_kernel, _bsmc_kernel.OUT, "O_", "N_OUT"),
        (_fused_kernel, _fused_kernel.OBS, "B_", "N_OBS"),
        (_fused_kernel, _fused_kernel.WORK, "W_", "N_WORK"),
        (_fused_kernel, _fused_kernel.CFG, "C_", "N_CFG"),
        (_rigid, _rigid.JOINT, "B_", "NB"),
        (_rigid, _rigid.TAIL, "G_", "N_BODY"),
        (_rigid, _rigid.WORKSPACE, "WS_", "N_WS"),
        (_rk4, _rk4.FRIC, "F_", "N_FRIC"),
    ]


@pytest.mark.parametrize("index", range(13))
def test_every_constant_is_its_layouts_offset_and_no_blocks_overlap(index):
    module, lay, prefix, size = _layouts()[index]
    assert check_constants(module, lay, prefix, size) == []


def test_the_layouts_cover_the_arrays_the_kernels_are_given():
    from hydroarm.actuators import ArmActuators, kernel
    from hydroarm.control import _bsmc_kernel as k
    from hydroarm.control import _fused_kernel as f
    from hydroarm.control.interface import RECORD_ROWS

    assert kernel.GLOBAL.base == 3 * kernel.NA and ArmActuators.paper().packed_params.shape == (kernel.N_PARAMS,)
    assert [f.WORK.widths[n] for n in ("STATE", "OUT", "REC", "OBS")] == [k.N_STATE, k.N_OUT, len(RECORD_ROWS), f.N_OBS]
    rows = [f.R_U, f.R_S1, f.R_S2, f.R_X3D, f.R_K1, f.R_KM, f.R_DHAT, f.R_SAT]
    assert len(set(rows)) == len(rows) and all(0 <= r < f.N_REC for r in rows)


def test_the_plant_packs_fric_by_its_layout():
    """The plant's ``fric`` (the packing side, ``_rk4.pack_fric``) holds each block where the RK4
    kernel reads it: the joint friction, the URDF's limits as stops and the stop constants, each
    distinct per joint so a shifted or swapped block shows."""
    from hydroarm.actuators import ArmActuators

    from hydroarm.arm import load_arm
    from hydroarm.sim import _rk4
    from hydroarm.sim.plant import STOP_DAMPING, STOP_ONSET, STOP_STIFFNESS, Plant

    arm = load_arm()
    b = (1.5, 2.5, 0.75)
    plant = Plant(arm, ArmActuators.paper(), joint_friction=b)
    f, lay = plant.fric, _rk4.FRIC
    assert f.shape == (_rk4.N_FRIC,) == (lay.size,)
    assert f[lay.slice("B")].tolist() == list(b)
    assert f[lay.slice("QMIN")].tolist() == arm.lower_limits.tolist()
    assert f[lay.slice("QMAX")].tolist() == arm.upper_limits.tolist()
    assert (f[_rk4.F_KSTOP], f[_rk4.F_CSTOP], f[_rk4.F_DSTOP]) == (STOP_STIFFNESS, STOP_DAMPING, STOP_ONSET)
    assert Plant(arm, ArmActuators.paper(), stops=False).fric[_rk4.F_KSTOP] == 0.0


def _copy(module) -> types.ModuleType:
    fake = types.ModuleType(module.__name__)
    fake.__dict__.update({k: v for k, v in vars(module).items() if not k.startswith("__")})
    return fake


def test_a_block_added_by_hand_on_top_of_another_is_found():
    from hydroarm.actuators import kernel
    from hydroarm.control import _fused_kernel

    work = _copy(_fused_kernel)
    work.W_DIAG = 20  # a diagnostic row guessed at the observer's first row
    problems = check_constants(work, _fused_kernel.WORK, "W_", "N_WORK")
    assert any("overlap" in p for p in problems) and any("W_DIAG" in p for p in problems), problems

    prm = _copy(kernel)
    prm.I_V02 = prm.I_V01  # chamber 2's dead volume read from chamber 1's entry
    problems = check_constants(prm, kernel.ACTUATOR, "I_", "NA")
    assert any("overlap" in p for p in problems) and any("I_V02" in p for p in problems), problems

    short = _copy(_fused_kernel)
    short.N_WORK = 20  # a size that no longer holds the observer
    assert check_constants(short, _fused_kernel.WORK, "W_", "N_WORK") != []

    from hydroarm.sim import _rk4

    fric = _copy(_rk4)
    fric.F_STOP_GAP = 9  # a new stop constant guessed at the stiffness's entry
    problems = check_constants(fric, _rk4.FRIC, "F_", "N_FRIC")
    assert any("overlap" in p for p in problems) and any("F_STOP_GAP" in p for p in problems), problems


def test_layout_offsets_sizes_and_errors():
    lay = layout(("A", 1), ("B", 3), ("C", 2), base=10)
    assert (lay["A"], lay["B"], lay["C"], lay.size, lay.end) == (10, 11, 14, 6, 16)
    assert lay.slice("B") == slice(11, 14) and lay.overlaps() == []
    overlapping = Layout((("A", 2), ("B", 1)))
    overlapping.offsets["B"] = 1  # what a hand-kept offset does
    assert overlapping.overlaps() == [("A", "B")]
    for bad in ((("A", 1), ("A", 1)), (("A", 0),), (("1x", 1),), (("A", 1.5),)):
        with pytest.raises(ValueError):
            layout(*bad)


def test_the_layout_module_is_in_the_numba_cache_key():
    """The offsets are compiled in, so a change of hydroarm/_layout.py must give a fresh cache."""
    keyed = {p.name for p in _jit_cache.kernel_paths(_jit_cache.KERNEL_FILES + _jit_cache.CONSTANT_FILES)}
    assert "_layout.py" in keyed and "interface.py" in keyed
