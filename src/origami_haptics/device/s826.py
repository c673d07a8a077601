"""Sensoray 826 backend: motor currents out through the DACs, encoder counts in through the counters.

Channels and scaling follow docs/device-facts.md §3 (from the model's ``daq`` and ``amplifier``): DAC channels 0-3 drive
legs 1-4 through the ±5 V range at 16 bits into a voltage-controlled current source of 0.1 A/V, so 1 LSB is
10 V / 65536 = 153 µV = 15.3 µA and code 0x8000 is 0 A; counters 0-3 count the encoders in quadrature ×4 mode.

Safety, in the order :meth:`S826Backend.open` does it (the tests check this order against a stand-in library):

1. ``S826_SystemOpen``; the board must be among those it reports.
2. The safe-mode DAC values are set to 0 A. The watchdog is armed by :meth:`S826Backend.arm` after homing (timer 0
   = ``watchdog_timeout`` with "activate safe mode upon timer 0 timeout", ``S826_WD_SEN``) and kicked from then on
   (the CLI kicks it while the operator reads a prompt); :meth:`enable` reads its status and refuses if it tripped.
   If the program stops kicking it — it hangs, crashes or is killed — the board itself switches every DAC to 0 A
   within the timeout.
3. The run-mode DACs are set to 0 A, then safe mode is left.
4. The counters are put in quadrature ×4 mode with a preload of 0 applied at start, and started.

Every tick: ``write_currents`` (four ``S826_DacDataWrite``), ``read_counts`` (four ``S826_CounterRead`` plus, if
``check_quadrature``, a non-blocking ``S826_CounterSnapshotRead`` each, whose ``S826_SSRMASK_QUADERR`` reason bit
reports a quadrature error: no other snapshot source is enabled), ``feed_watchdog`` (``S826_WatchdogKick``) and
``tick`` (``S826_SafeControlRead``: a watchdog that tripped anyway is reported as a fault).
:meth:`close` writes 0 A to every DAC and disarms the watchdog only if every one of those writes succeeded;
otherwise it forces safe mode and leaves the watchdog armed as the backstop, then calls ``S826_SystemClose``. Any call that returns
an error code raises :class:`DaqError` (function, arguments, code and its meaning) after trying to write 0 A.

The driver was written against Sensoray's published ``826api.h``; it has not been run on a real board here.
"""

from __future__ import annotations

import ctypes
import math
from typing import TYPE_CHECKING

import numpy as np

from origami_haptics._util.vendor import VendorLibraryError, load_vendor_library
from origami_haptics.errors import DaqError, InputError, OrigamiHapticsError  # noqa: F401 - re-exported

if TYPE_CHECKING:
    from origami_haptics.model.params import DeviceModel

__all__ = ["S826Backend", "DaqError", "VendorLibraryError", "S826_ERRORS"]

#: Error codes of the Sensoray 826 API (826api.h): code → (name, meaning). Registered with :class:`DaqError` for
#: its messages (the board's table beside its driver, not in the package's bottom layer).
S826_ERRORS = {
    0: ("S826_ERR_OK", "no error"),
    -1: ("S826_ERR_BOARD", "illegal board number"),
    -2: ("S826_ERR_VALUE", "illegal argument value"),
    -3: ("S826_ERR_NOTREADY", "device not ready or timeout waiting for device"),
    -4: ("S826_ERR_CANCELLED", "wait cancelled"),
    -5: ("S826_ERR_DRIVER", "driver call failed"),
    -6: ("S826_ERR_MISSEDTRIG", "missed ADC trigger"),
    -9: ("S826_ERR_DUPADDR", "two boards set to the same board number"),
    -10: ("S826_ERR_BOARDCLOSED", "board is not open"),
    -11: ("S826_ERR_CREATEMUTEX", "cannot create mutex"),
    -12: ("S826_ERR_MEMORYMAP", "cannot map the board to memory"),
    -13: ("S826_ERR_MALLOC", "cannot allocate memory"),
    -15: ("S826_ERR_FIFOOVERFLOW", "counter snapshot FIFO overflowed"),
    -16: ("S826_ERR_LOCALBUS", "cannot read the local bus"),
}


DaqError.code_tables["S826_"] = S826_ERRORS

_U = ctypes.c_uint
_PU = ctypes.POINTER(ctypes.c_uint)
_I = ctypes.c_int

_NOTREADY = -3
_DAC_SPAN = {5.0: 2, 10.0: 3}  # S826_DAC_SPAN_5_5, S826_DAC_SPAN_10_10 (bipolar spans)
_CM_K_QUADX4 = 7 << 4
_CM_PX_START = 1 << 24
_SSRMASK_QUADERR = 1 << 8
_WD_SEN = 1 << 4
_SAFEN_SWE, _SAFEN_SWD = 1 << 1, 1 << 0
_CONFIG_SAF = 1 << 1
_BITWRITE, _BITCLR = 0, 1
_KICK = 0x5A55AA5A  # the value S826_WatchdogKick expects
_WD_CLOCK = 50e6  # watchdog timers count at 50 MHz (20 ns)

_PROTOTYPES = {
    "S826_SystemOpen": (_I, []),
    "S826_SystemClose": (_I, []),
    "S826_VersionRead": (_I, [_U, _PU, _PU, _PU, _PU]),
    "S826_SafeWrenWrite": (_I, [_U, _U]),
    "S826_SafeControlRead": (_I, [_U, _PU]),
    "S826_SafeControlWrite": (_I, [_U, _U, _U]),
    "S826_DacRangeWrite": (_I, [_U, _U, _U, _U]),
    "S826_DacDataWrite": (_I, [_U, _U, _U, _U]),
    "S826_DacRead": (_I, [_U, _U, _PU, _PU, _U]),
    "S826_CounterModeWrite": (_I, [_U, _U, _U]),
    "S826_CounterPreloadWrite": (_I, [_U, _U, _U, _U]),
    "S826_CounterSnapshotConfigWrite": (_I, [_U, _U, _U, _U]),
    "S826_CounterStateWrite": (_I, [_U, _U, _U]),
    "S826_CounterRead": (_I, [_U, _U, _PU]),
    "S826_CounterSnapshotRead": (_I, [_U, _U, _PU, _PU, _PU, _U]),
    "S826_WatchdogConfigWrite": (_I, [_U, _U, _U * 5]),
    "S826_WatchdogEnableWrite": (_I, [_U, _U]),
    "S826_WatchdogKick": (_I, [_U, _U]),
}
_INSTALL = ("Install Sensoray's Model 826 Linux SDK (driver module and lib826_64.so, from sensoray.com) or, on "
            "Windows, its s826.dll.")


class S826Backend:
    """The real device through a Sensoray 826 board (see the module docstring for the safety sequence).

    Parameters
    ----------
    model : DeviceModel
        Channels (``daq``), DAC range and bits, the amplifier's transconductance [A/V] and current limit [A].
    board : int
        Board number set by the board's switches (0-15).
    library : path, optional
        The 826 library; default ``$OHD_S826_LIB``, then ``lib826_64.so`` / ``s826`` on the loader's path.
    watchdog_timeout : float
        Seconds without a kick after which the board zeroes every DAC (default 20 ms ≈ 38 periods at 1900 Hz).
    current_signs, encoder_signs : sequence of ±1
        Wiring direction per leg: a positive current must turn the gearhead output towards positive ψ, and the
        counts must then increase (from the calibration file).
    dac_offsets : sequence of float
        Voltage [V] per channel added to every setpoint, to trim the amplifiers' zero-current offsets.
    check_quadrature : bool
        Poll each counter's snapshot FIFO every tick for quadrature errors (four more calls per tick).
    """

    name = "s826"

    def __init__(self, model: "DeviceModel", *, board: int = 0, library: object | None = None,
                 watchdog_timeout: float = 0.02, current_signs=(1, 1, 1, 1), encoder_signs=(1, 1, 1, 1),  # noqa: ANN001
                 dac_offsets=(0.0, 0.0, 0.0, 0.0), check_quadrature: bool = True) -> None:  # noqa: ANN001
        daq, amp = model.daq, model.amplifier
        if isinstance(board, bool) or not isinstance(board, int) or not 0 <= board <= 15:
            raise InputError(f"board must be an integer 0..15 (the board's switch setting), got {board!r}")
        if float(daq.dac_range) not in _DAC_SPAN:
            raise InputError(f"daq.dac_range = {daq.dac_range} V: the 826 offers only ±5 V and ±10 V")
        if daq.dac_bits != 16:
            raise InputError(f"daq.dac_bits = {daq.dac_bits}: the 826's DACs have 16 bits")
        for name, ch, hi in (("dac_channels", daq.dac_channels, 7), ("counter_channels", daq.counter_channels, 5)):
            if len(ch) != 4 or len(set(ch)) != 4 or not all(isinstance(c, int) and 0 <= c <= hi for c in ch):
                raise InputError(f"daq.{name} must be four different channels 0..{hi}, got {ch!r}")
        if not (math.isfinite(watchdog_timeout) and 1e-3 <= watchdog_timeout <= 10.0):
            raise InputError(f"watchdog_timeout must be within 1 ms .. 10 s, got {watchdog_timeout!r}")
        signs = {"current_signs": current_signs, "encoder_signs": encoder_signs}
        for name, s in signs.items():
            if len(s) != 4 or any(v not in (1, -1) for v in s):
                raise InputError(f"{name} must be four values of +1 or -1, got {s!r}")
        off = np.asarray(dac_offsets, dtype=float)
        if off.shape != (4,) or not np.all(np.isfinite(off)) or np.any(np.abs(off) > 0.1 * daq.dac_range):
            raise InputError(f"dac_offsets must be four finite voltages within ±{0.1 * daq.dac_range:g} V, got {dac_offsets!r}")
        self.model = model
        self.board = board
        self.library = library
        self.watchdog_timeout = float(watchdog_timeout)
        self.check_quadrature = check_quadrature
        self.dac = tuple(int(c) for c in daq.dac_channels)
        self.counters = tuple(int(c) for c in daq.counter_channels)
        self._span = _DAC_SPAN[float(daq.dac_range)]
        self._half = 1 << (daq.dac_bits - 1)  # code of 0 V
        self._top = (1 << daq.dac_bits) - 1
        # code per ampere: (codes per volt) / (amperes per volt), signed per leg
        self._code_per_amp = [s * self._half / daq.dac_range / amp.transconductance for s in current_signs]
        self._offset_codes = [o * self._half / daq.dac_range for o in off]
        self._enc_sign = np.array(encoder_signs, dtype=np.int64)
        self.current_limit = amp.current_limit
        self._lib: ctypes.CDLL | None = None
        self._cur = np.zeros(4)
        self._counts = np.zeros(4, dtype=np.int64)
        self._val, self._ts, self._why = _U(), _U(), _U()
        self.fault: str | None = None
        self.saturations = 0
        self.identity = "s826 (not open)"
        self._zeroing = False
        self.armed = False

    # -- helpers -----------------------------------------------------------------------------------------------

    def _call(self, name: str, *args: object) -> int:
        rc = getattr(self._lib, name)(*args)
        if rc < 0:
            self._failed(name, tuple(_plain(a) for a in args), rc)
        return rc

    def _failed(self, name: str, args: tuple, rc: int) -> None:
        """0 A on every DAC, then the error (called for any call that returned an error code)."""
        self._emergency_zero()
        raise DaqError(name, args, rc)

    def _emergency_zero(self) -> None:
        """Best effort: 0 A on every DAC after a failed call (errors here are ignored; the watchdog backs it up)."""
        if self._zeroing or self._lib is None:
            return
        self._zeroing = True
        try:
            for ch in self.dac:
                self._lib.S826_DacDataWrite(self.board, ch, self._zero_code(ch), 0)
            self._cur[:] = 0.0
        finally:
            self._zeroing = False

    def _zero_code(self, ch: int) -> int:
        return int(round(self._half + self._offset_codes[self.dac.index(ch)]))

    # -- Backend protocol --------------------------------------------------------------------------------------

    def open(self) -> None:
        """Open the board and bring it to a safe state with 0 A (steps 1, 2 without arming, 3 and 4 of the module
        docstring); raises :class:`DaqError` on a failed call, or if the board is missing."""
        self._lib = load_vendor_library("Sensoray 826", explicit=self.library, env_var="OHD_S826_LIB",
                                        names=("826_64", "826", "s826"), install_hint=_INSTALL,
                                        prototypes=_PROTOTYPES)
        mask = self._lib.S826_SystemOpen()
        if mask < 0:
            self._lib.S826_SystemClose()
            self._lib = None
            raise DaqError("S826_SystemOpen", (), mask)
        if not mask & (1 << self.board):
            found = [b for b in range(16) if mask & (1 << b)]
            self._lib.S826_SystemClose()
            self._lib = None
            raise DaqError("S826_SystemOpen", (), mask, detail=(
                f"no Sensoray 826 board number {self.board}; boards found: {found or 'none'} "
                "(check the board's ID switches and that the 826 kernel driver is loaded)"))
        try:
            v = [_U() for _ in range(4)]
            self._call("S826_VersionRead", self.board, *[ctypes.byref(x) for x in v])
            self.identity = (f"s826 board {self.board} (API {v[0].value:#x}, driver {v[1].value:#x}, "
                             f"board rev {v[2].value:#x}, FPGA {v[3].value:#x})")
            self._set_safe_values()
            for ch in self.dac:  # run-mode DACs to 0 A, then leave safe mode
                self._call("S826_DacRangeWrite", self.board, ch, self._span, 0)
                self._call("S826_DacDataWrite", self.board, ch, self._zero_code(ch), 0)
            self._leave_safe_mode()
            for ch in self.counters:
                self._call("S826_CounterModeWrite", self.board, ch, _CM_K_QUADX4 | _CM_PX_START)
                self._call("S826_CounterPreloadWrite", self.board, ch, 0, 0)
                self._call("S826_CounterSnapshotConfigWrite", self.board, ch, 0, _BITWRITE)
                self._call("S826_CounterStateWrite", self.board, ch, 1)
            self._call("S826_WatchdogKick", self.board, _KICK)
        except BaseException:
            self._lib.S826_SystemClose()
            self._lib = None
            raise
        self._cur[:] = 0.0
        self.fault = None
        # the per-tick functions, bound once (an attribute lookup per call costs as much as the call)
        lib = self._lib
        self._f_dac, self._f_read, self._f_snap = lib.S826_DacDataWrite, lib.S826_CounterRead, lib.S826_CounterSnapshotRead
        self._f_kick, self._f_safe = lib.S826_WatchdogKick, lib.S826_SafeControlRead
        self._ref_val, self._ref_ts, self._ref_why = ctypes.byref(self._val), ctypes.byref(self._ts), ctypes.byref(self._why)

    def _set_safe_values(self) -> None:
        self._call("S826_SafeWrenWrite", self.board, _SAFEN_SWE)
        for ch in self.dac:  # what the DACs output once the watchdog fires: 0 A
            self._call("S826_DacRangeWrite", self.board, ch, self._span, 1)
            self._call("S826_DacDataWrite", self.board, ch, self._zero_code(ch), 1)
        self._call("S826_SafeWrenWrite", self.board, _SAFEN_SWD)

    def arm(self) -> None:
        """Arm the board's watchdog (after homing; kicked every tick from then on): timer 0 = ``watchdog_timeout``,
        safe mode (every DAC at 0 A) when it runs out."""
        timers = (_U * 5)(int(round(self.watchdog_timeout * _WD_CLOCK)), 1, 1, 0, 0)
        self._call("S826_SafeWrenWrite", self.board, _SAFEN_SWE)
        self._call("S826_WatchdogConfigWrite", self.board, _WD_SEN, timers)
        self._call("S826_WatchdogEnableWrite", self.board, 1)
        self._call("S826_SafeWrenWrite", self.board, _SAFEN_SWD)
        self._call("S826_WatchdogKick", self.board, _KICK)
        self.armed = True

    _arm_watchdog = arm

    def _leave_safe_mode(self) -> None:
        # inside a write-enable window, in case the board protects the SAF bit like the other safe-mode registers
        self._call("S826_SafeWrenWrite", self.board, _SAFEN_SWE)
        self._call("S826_SafeControlWrite", self.board, _CONFIG_SAF, _BITCLR)
        self._call("S826_SafeWrenWrite", self.board, _SAFEN_SWD)

    def enable(self) -> None:
        """Read the watchdog's status (it must not have tripped since it was armed: the program stalled at a prompt
        or while homing) and kick it. Raises :class:`WatchdogError` if it tripped (the outputs are at 0 A)."""
        from origami_haptics.errors import WatchdogError

        self._call("S826_SafeControlRead", self.board, self._ref_val)
        if self._val.value & _CONFIG_SAF:
            self.fault = "the 826 watchdog tripped before enable"
            raise WatchdogError("the 826 watchdog tripped between homing and enable (the program was not kicking "
                                "it): the outputs are in safe mode at 0 A; restart the run")
        self._call("S826_WatchdogKick", self.board, _KICK)
        self.fault = None

    def close(self) -> None:
        """0 A on every DAC; disarm the watchdog only if every channel reads back 0 A (else force safe mode and leave
        the watchdog armed); close the system."""
        if self._lib is None:
            return
        first: BaseException | None = None
        zeroed = True
        for ch in self.dac:
            rc = self._lib.S826_DacDataWrite(self.board, ch, self._zero_code(ch), 0)
            if rc < 0:
                zeroed = False
                first = first or DaqError("S826_DacDataWrite", (self.board, ch, self._zero_code(ch), 0), rc)
        self._cur[:] = 0.0
        if zeroed:  # a write that returned OK is not proof: read every channel back (a stuck output stage)
            rng, sp = ctypes.c_uint(), ctypes.c_uint()
            for ch in self.dac:
                rc = self._lib.S826_DacRead(self.board, ch, ctypes.byref(rng), ctypes.byref(sp), 0)
                if rc < 0 or sp.value != self._zero_code(ch):
                    zeroed = False
                    first = first or DaqError("S826_DacRead", (self.board, ch), rc, detail=None if rc < 0 else (
                        f"DAC {ch} reads back code {sp.value}, not the 0 A code {self._zero_code(ch)}: outputs left "
                        "in safe mode with the watchdog armed"))
        try:
            if zeroed:  # disarm only when every channel reads back 0 A
                self._call("S826_SafeWrenWrite", self.board, _SAFEN_SWE)
                self._call("S826_WatchdogEnableWrite", self.board, 0)
                self._call("S826_SafeWrenWrite", self.board, _SAFEN_SWD)
            else:  # otherwise force safe mode (0 A) and leave the watchdog armed as the backstop
                self._lib.S826_SafeWrenWrite(self.board, _SAFEN_SWE)
                self._lib.S826_SafeControlWrite(self.board, _CONFIG_SAF, 2)  # S826_BITSET
                self._lib.S826_SafeWrenWrite(self.board, _SAFEN_SWD)
        except DaqError as exc:
            first = first or exc
        finally:
            self._lib.S826_SystemClose()
            self._lib = None
        if first is not None:
            raise first

    def write_currents(self, currents: np.ndarray) -> None:
        """Write four currents to the DACs, clipped to the current limit (a non-finite one becomes 0 A and a fault).

        Parameters
        ----------
        currents : array_like, shape (4,)
            Motor currents [A], legs 1-4.
        """
        if self._lib is None:
            raise OrigamiHapticsError("the 826 backend is not open")
        c = currents.tolist() if isinstance(currents, np.ndarray) else list(currents)
        if len(c) != 4:
            raise InputError(f"four currents expected, got {len(c)}")
        lim, board, half, top = self.current_limit, self.board, self._half, self._top
        for i in range(4):
            ci = float(c[i])
            if not math.isfinite(ci):
                ci = 0.0
                self.fault = f"non-finite current command for leg {i + 1}"
            elif ci > lim or ci < -lim:
                self.saturations += 1
                ci = lim if ci > 0 else -lim
            code = int(round(half + self._offset_codes[i] + ci * self._code_per_amp[i]))
            code = 0 if code < 0 else (top if code > top else code)
            rc = self._f_dac(board, self.dac[i], code, 0)
            if rc < 0:
                self._failed("S826_DacDataWrite", (board, self.dac[i], code, 0), rc)
            self._cur[i] = ci

    def read_counts(self) -> np.ndarray:
        """Read the four encoder counters (and, with ``check_quadrature``, their quadrature-error flags).

        Returns
        -------
        numpy.ndarray, shape (4,), int64
            Encoder counts (dimensionless), times the encoder signs.
        """
        if self._lib is None:
            raise OrigamiHapticsError("the 826 backend is not open")
        board, val, why = self.board, self._val, self._why
        for i, ch in enumerate(self.counters):
            rc = self._f_read(board, ch, self._ref_val)
            if rc < 0:
                self._failed("S826_CounterRead", (board, ch, "&counts"), rc)
            v = val.value
            self._counts[i] = v - (1 << 32) if v >= 1 << 31 else v  # 32-bit two's complement
            if self.check_quadrature:
                rc = self._f_snap(board, ch, self._ref_val, self._ref_ts, self._ref_why, 0)
                if rc == 0 and why.value & _SSRMASK_QUADERR:
                    self.fault = f"quadrature error on counter {ch} (leg {i + 1}): encoder signal lost or noisy"
                elif rc < 0 and rc != _NOTREADY:
                    self._failed("S826_CounterSnapshotRead", (board, ch, "&value", "&tstamp", "&reason", 0), rc)
        return self._counts * self._enc_sign

    def feed_watchdog(self) -> None:
        """Kick the board's watchdog (``S826_WatchdogKick``)."""
        rc = self._f_kick(self.board, _KICK)
        if rc < 0:
            self._failed("S826_WatchdogKick", (self.board, _KICK), rc)

    def tick(self) -> None:
        """Check the safe-mode status (``S826_SafeControlRead``): a watchdog that tripped is reported as ``fault``."""
        # hardware runs by itself; check that the watchdog has not put the outputs in safe mode behind our back
        rc = self._f_safe(self.board, self._ref_val)
        if rc < 0:
            self._failed("S826_SafeControlRead", (self.board, "&settings"), rc)
        if self._val.value & _CONFIG_SAF:
            self.fault = "the 826 watchdog tripped: every DAC is in safe mode (0 A)"

    @property
    def currents(self) -> np.ndarray:
        """The currents last written [A] (after the limit)."""
        return self._cur.copy()


def _plain(a: object) -> object:
    """An argument as it reads in a message (pointers by name)."""
    if isinstance(a, (int, float, str)):
        return a
    return type(a).__name__
