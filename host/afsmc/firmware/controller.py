"""FixedController: the firmware core (build/host/libafsmc.so) stepped in process, behind the
same Controller protocol as the float reference."""

from __future__ import annotations

import ctypes

from afsmc.controller import ControlInput, ControlOutput
from afsmc.firmware import convert, lib
from afsmc.firmware.convert import RawInput, RawParams


class ConfigureError(convert.ConversionError):
    """afsmc_configure refused the raw parameters."""

    def __init__(self, code: int) -> None:
        self.code = code
        self.status = lib.status_name(code)
        super().__init__(f"firmware refused the parameters: {lib.status_message(code)}")


class FixedController:
    """`FixedController(scenario)`: raw params from the scenario's controller section and
    control rate (one conversion, afsmc.firmware.convert), D^ = 0."""

    name = "fixed"

    def __init__(self, scenario, thrust_limit_N: float | None = None) -> None:
        raw = convert.to_raw_params(scenario.controller, scenario.sim.control_rate_hz,
                                    thrust_limit_N)
        self._init_raw(raw)

    @classmethod
    def from_raw(cls, raw: RawParams) -> "FixedController":
        self = cls.__new__(cls)
        self._init_raw(raw)
        return self

    def _init_raw(self, raw: RawParams) -> None:
        self._lib = lib.load()
        self.raw_params = raw
        p = lib.Params()
        for f, _ in lib.Params._fields_:
            if f == "centres_q4":
                for i, c in enumerate(raw.centres_q4):
                    p.centres_q4[i] = c
            else:
                setattr(p, f, getattr(raw, f))
        self._params = p
        self._cfg = lib.Config()
        code = self._lib.afsmc_configure(ctypes.byref(self._cfg), ctypes.byref(p))
        if code != 0:
            raise ConfigureError(code)
        self._state = lib.State()
        self._in = lib.Input()
        self._out = lib.Output()
        self._lib.afsmc_reset(ctypes.byref(self._state))
        self.last: lib.Output = self._out

    def reset(self) -> None:
        self._lib.afsmc_reset(ctypes.byref(self._state))

    def step_raw(self, raw: RawInput) -> lib.Output:
        """One firmware step on raw int32 words; returns the (reused) raw output struct."""
        i = self._in
        (i.depth_um, i.velocity_um_s, i.z_d_um, i.z_d_dot_um_s, i.z_d_ddot_um_s2) = raw.as_tuple()
        self._lib.afsmc_step(ctypes.byref(self._cfg), ctypes.byref(self._state),
                             ctypes.byref(i), ctypes.byref(self._out))
        return self._out

    def step(self, inp: ControlInput) -> ControlOutput:
        o = self.step_raw(convert.quantise_input(inp))
        return ControlOutput(u_N=convert.thrust_N(o.thrust_uN), s_m_s=convert.s_m_s(o.s_q4),
                             d_hat_N=convert.force_N(o.d_hat_uN), K_N=convert.force_N(o.k_uN),
                             u_raw=int(o.thrust_uN))

    def c_stepper(self) -> "_FixedCStepper | None":
        """This controller as a C stepper of the closed loop's kernel (afsmc.loop_kernel):
        afsmc_step on the same structs, called from C. None without the kernel."""
        from afsmc import loop_kernel

        cls = type(self)
        if cls.step is not FixedController.step or cls.step_raw is not FixedController.step_raw:
            return None   # a subclass that steps differently keeps its own step()
        k = loop_kernel.load()
        return None if k is None else _FixedCStepper(self, k)

    def sat_events(self) -> dict[str, int]:
        """The firmware's saturation counters, by variable."""
        return {n: int(self._state.sat_events[k]) for k, n in enumerate(lib.SAT_NAMES)}

    def d_hat_vector_N(self) -> list[float]:
        return [convert.d_hat_q32_N(self._state.d_hat_q32[r]) for r in range(lib.NSETS)]

    def partition(self, s_q4: int) -> tuple[int, int]:
        idx, w = lib.i32(), lib.i32()
        self._lib.afsmc_partition(ctypes.byref(self._cfg), s_q4, ctypes.byref(idx), ctypes.byref(w))
        return idx.value, w.value

    @property
    def steps(self) -> int:
        return int(self._state.steps)

    def close(self) -> None:
        pass


class _FixedCtx(ctypes.Structure):
    """loop_kernel.c's lk_fixed."""
    _fields_ = [(f, ctypes.c_void_p) for f in ("step", "cfg", "state", "inp", "out")]


class _FixedCStepper:
    def __init__(self, ctl: FixedController, kernel) -> None:
        c = self._c = _FixedCtx()
        c.step = ctypes.cast(ctl._lib.afsmc_step, ctypes.c_void_p).value
        c.cfg, c.state = ctypes.addressof(ctl._cfg), ctypes.addressof(ctl._state)
        c.inp, c.out = ctypes.addressof(ctl._in), ctypes.addressof(ctl._out)
        self.fn = ctypes.cast(kernel.lk_fixed_step, ctypes.c_void_p).value
        self.ctx = ctypes.addressof(c)
        self.timings: dict[str, float] = {}

    def begin(self) -> None:
        pass

    def end(self) -> None:
        pass

    def raise_error(self, code: int, t_s: float, *values: float) -> None:
        raise ValueError("cannot quantise NaN")
