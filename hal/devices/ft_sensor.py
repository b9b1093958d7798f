"""Host-side driver of the 6-axis force/torque sensor."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Mapping

import numpy as np

from ..protocol import DeviceLayout
from ..schema import ErrorFactory, Field
from .base import Device
from .config import DeviceConfig, signal_range

__all__ = ["FTSensorConfig", "FT_SENSOR_SCHEMA", "finish_ft_sensor", "FTState", "FTSensor"]

_new_object = object.__new__


@dataclass(frozen=True)
class FTSensorConfig(DeviceConfig):
    """F/T sensor settings (host and emulator).

    Attributes
    ----------
    force_range, moment_range : float
        Rated range per axis, N and N m; beyond it the sample is ``out_of_range``.
    sigma_force, sigma_moment : float
        Emulator noise standard deviation per axis, N and N m.
    bias_force, bias_moment : tuple of float
        Emulator bias, N and N m (sensor frame).
    counts_per_force, counts_per_torque : float or None
        ``counts`` profile: counts per N and per N m of the frames (the sensor's calibration);
        None for the ``coarse`` profile, whose DBC carries the scaling.
    """

    force_range: float = 500.0
    moment_range: float = 20.0
    sigma_force: float = 0.05
    sigma_moment: float = 0.0025
    bias_force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    bias_moment: tuple[float, float, float] = (0.0, 0.0, 0.0)
    counts_per_force: float | None = None
    counts_per_torque: float | None = None


#: Keys of an ``ft_sensor`` table beyond the common ones.
FT_SENSOR_SCHEMA = {
    "force_range": Field(float, 500.0, gt=0.0, doc="rated force range per axis, N"),
    "moment_range": Field(float, 20.0, gt=0.0, doc="rated moment range per axis, N m"),
    "sigma_force": Field(float, 0.05, ge=0.0, doc="emulator force noise per axis, N"),
    "sigma_moment": Field(float, 0.0025, ge=0.0, doc="emulator moment noise per axis, N m"),
    "bias_force": Field("vector", (0.0, 0.0, 0.0), length=3, doc="emulator force bias [x, y, z], N"),
    "bias_moment": Field("vector", (0.0, 0.0, 0.0), length=3, doc="emulator moment bias [x, y, z], N m"),
    "counts_per_force": Field(float, None, gt=0.0, doc="counts profile: counts per N of the frames (default "
                              "1e6 on CAN FD, as ATI's calibrations; classic: the most whole counts per N for "
                              "which force_range fits int16)"),
    "counts_per_torque": Field(float, None, gt=0.0, doc="counts profile: counts per N m of the frames (default "
                               "1e6 on CAN FD; classic: the most whole counts per N m for which moment_range "
                               "fits int16)"),
}


def finish_ft_sensor(values: dict[str, Any], layout: DeviceLayout, key: str,
                     error: ErrorFactory) -> dict[str, Any]:
    """The rated ranges must fit the frames; vectors as tuples (see :class:`hal.registry.DeviceType`)."""
    fd = layout.fd
    f_lo, f_hi = signal_range(layout, "wrench" if fd else "force", "Fx")
    m_lo, m_hi = signal_range(layout, "wrench" if fd else "moment", "Tx")
    values = dict(values)
    if layout.profile == "counts":
        for name, rng, lo, hi in (("counts_per_force", "force_range", f_lo, f_hi),
                                  ("counts_per_torque", "moment_range", m_lo, m_hi)):
            if values.get(name) is None:
                values[name] = 1e6 if fd else float(math.floor(min(-lo, hi) / values[rng]))
            if values[name] * values[rng] > min(-lo, hi):
                raise error(f"{rng} {values[rng]} at {name} {values[name]:g} exceeds the frame's "
                            f"{int(min(-lo, hi))} counts", key=f"{key}.{name}",
                            allowed=f"<= {min(-lo, hi) / values[rng]:g}")
        cpf, cpt = values["counts_per_force"], values["counts_per_torque"]
        f_lo, f_hi, m_lo, m_hi = f_lo / cpf, f_hi / cpf, m_lo / cpt, m_hi / cpt
    else:
        for name in ("counts_per_force", "counts_per_torque"):
            if values.get(name) is not None:
                raise error(f"{name} is a key of the counts profile; the coarse DBC carries its scaling",
                            key=f"{key}.{name}", allowed='profile = "counts", or no key')
            values[name] = None
    if values["force_range"] > min(-f_lo, f_hi):
        raise error(f"force_range {values['force_range']} N exceeds what the frame can carry",
                    key=f"{key}.force_range", allowed=f"<= {min(-f_lo, f_hi)} N")
    if values["moment_range"] > min(-m_lo, m_hi):
        raise error(f"moment_range {values['moment_range']} N m exceeds what the frame can carry",
                    key=f"{key}.moment_range", allowed=f"<= {min(-m_lo, m_hi)} N m")
    return {**values, "bias_force": tuple(values["bias_force"]), "bias_moment": tuple(values["bias_moment"]),
            "heartbeat_hz": 0.0}



@dataclass(frozen=True)
class FTState:
    """Latest wrench measured by an F/T sensor.

    Attributes
    ----------
    force : numpy.ndarray, shape (3,)
        Force in the sensor frame, N.
    moment : numpy.ndarray, shape (3,)
        Moment in the sensor frame, N m.
    saturated, warning, error : bool
        Status flags of the last frame(s).
    counter : int or None
        Rolling counter of the last sample.
    sample_cycle : int
        Host cycle in which the last sample arrived (-1: none yet).
    age_cycles : int
        Cycles since then.
    valid : bool
        A sample arrived, no timeout, no error flag, not stuck.
    """

    force: np.ndarray
    moment: np.ndarray
    saturated: bool
    warning: bool
    error: bool
    counter: int | None
    sample_cycle: int
    age_cycles: int
    valid: bool

    @property
    def wrench(self) -> np.ndarray:
        """``[Fx, Fy, Fz, Tx, Ty, Tz]`` in N and N m."""
        return np.concatenate((self.force, self.moment))

    def as_dict(self, prefix: str = "") -> dict[str, float]:
        names = ("force_x", "force_y", "force_z", "moment_x", "moment_y", "moment_z")
        out = {f"{prefix}{n}": float(v) for n, v in zip(names, self.wrench, strict=False)}
        out[f"{prefix}valid"] = float(self.valid)
        return out


class FTSensor(Device):
    """Host-side F/T sensor driver.

    Decodes the force and moment frames (classic layout) or the wrench frame
    (FD layout) into N and N m and checks them: out of the rated range or the
    Saturated flag -> ``out_of_range``; Error flag -> ``fault_bits``; plus the
    counter, timeout, late and stuck checks of :class:`~hal.devices.base.Device`.

    Parameters
    ----------
    config : FTSensorConfig or mapping
        Device table (see :mod:`hal.devices.config`).
    fd : bool
        CAN FD layout (only used when ``config`` is a mapping).
    """

    config: FTSensorConfig
    device_type = "ft_sensor"
    #: State interfaces (force N, moment N m, sensor frame; valid 0/1; host cycle of the last sample).
    state_interfaces = ("force_x", "force_y", "force_z", "moment_x", "moment_y", "moment_z", "valid",
                        "sample_cycle")
    #: A sensor takes no commands.
    command_interfaces = ()

    @classmethod
    def _axis(cls, name: str) -> tuple[str, int] | None:
        """``("force" | "moment", axis index)`` of a vector state interface, None for another name."""
        if name.startswith(("force_", "moment_")) and name in cls.state_interfaces:
            part, axis = name.split("_")
            return part, "xyz".index(axis)
        return None

    @classmethod
    def state_getter(cls, name: str) -> Callable[[Any], float]:
        """As :meth:`Device.state_getter`; ``force_x`` ... ``moment_z`` index the vectors."""
        axis = cls._axis(name)
        if axis is None:
            return super().state_getter(name)
        part, i = axis
        if part == "force":
            return lambda state: float(state.force[i])
        return lambda state: float(state.moment[i])

    @classmethod
    def value_getter(cls, name: str) -> Callable[[Any], float]:
        """As :meth:`Device.value_getter`; ``force_x`` ... ``moment_z`` without making the state."""
        axis = cls._axis(name)
        if axis is None:
            return super().value_getter(name)
        part, i = axis
        if part == "force":
            return lambda d: float(d._force[i])
        return lambda d: float(d._moment[i])

    @staticmethod
    def quantisation_step(config: FTSensorConfig, quantity: str) -> float | None:
        """``counts`` profile: one count of ``quantity`` (1 / counts per N or per N m); None otherwise
        (the coarse DBC's resolution applies)."""
        if config.counts_per_force is None or config.counts_per_torque is None:
            return None
        if quantity.startswith("force_"):
            return 1.0 / config.counts_per_force
        if quantity.startswith("moment_"):
            return 1.0 / config.counts_per_torque
        return None

    def __init__(self, config: FTSensorConfig | Mapping[str, Any], fd: bool = False) -> None:
        super().__init__(self.own_config(config, fd))
        cpf, cpt = self.config.counts_per_force, self.config.counts_per_torque
        #: per frame role: the unit of one count of each measured axis (None: the DBC scales)
        self._per_count: dict[str, tuple[float, ...]] | None = None
        if cpf is not None and cpt is not None:
            self._per_count = {"force": (1.0 / cpf,) * 3, "moment": (1.0 / cpt,) * 3,
                               "wrench": (1.0 / cpf,) * 3 + (1.0 / cpt,) * 3}
        self._roles = {}
        for role, fdef in self.layout.frames.items():
            idx = [fdef.codec.index(n) for n in fdef.measurement]
            self._roles[role] = (idx, fdef.codec.index("Saturated"), fdef.codec.index("Warning"),
                                 fdef.codec.index("Error"), fdef.codec.index("Counter"))
        self._reset_state()

    def _reset_state(self) -> None:
        self._force = [0.0, 0.0, 0.0]
        self._moment = [0.0, 0.0, 0.0]
        self._flags = {role: (False, False, False) for role in self.layout.frames}
        self._counter: int | None = None
        self._sample_cycle = -1
        self._cycle = -1

    def _on_frame(self, role: str, values: tuple, cycle: int, can_id: int) -> None:
        idx, i_sat, i_warn, i_err, i_cnt = self._roles[role]
        measured = [values[i] for i in idx]
        if self._per_count is not None:
            measured = [v * unit for v, unit in zip(measured, self._per_count[role])]
        if role == "force":
            self._force = measured
            axes = (("F", self.config.force_range, measured, "xyz"),)
        elif role == "moment":
            self._moment = measured
            axes = (("T", self.config.moment_range, measured, "xyz"),)
        else:
            self._force, self._moment = measured[:3], measured[3:]
            axes = (("F", self.config.force_range, measured[:3], "xyz"),
                    ("T", self.config.moment_range, measured[3:], "xyz"))
        sat, warn, err = bool(values[i_sat]), bool(values[i_warn]), bool(values[i_err])
        self._flags[role] = (sat, warn, err)
        self._counter = values[i_cnt]
        self._sample_cycle = cycle
        over = [f"{sym}{ax} = {v:g}" for sym, limit, vec, axn in axes for ax, v in zip(axn, vec, strict=False)
                if not (math.isfinite(v) and abs(v) <= limit)]
        if over or sat or err or self._active_conditions:  # (skip the string work in the common case)
            units = {"F": f"{self.config.force_range:g} N", "T": f"{self.config.moment_range:g} N m"}
            limits = " / ".join(units[a[0]] for a in axes)
            self._condition(cycle, f"range:{role}", bool(over) or sat, "out_of_range",
                            (f"{', '.join(over)} beyond the rated range {limits}" if over else
                             "sensor reports saturation") if (over or sat) else "", can_id)
            self._condition(cycle, f"error:{role}", err, "fault_bits", "sensor reports Error (data invalid)",
                            can_id)

    def _check_cycle(self, cycle: int) -> None:
        self._cycle = cycle

    # ------------------------------------------------------------------ state
    @property
    def state(self) -> FTState:
        """Latest measurement (:class:`FTState`)."""
        saturated = warning = error = False
        for sat, warn, err in self._flags.values():
            saturated = saturated or sat
            warning = warning or warn
            error = error or err
        received = self._sample_cycle >= 0
        # a new frozen FTState, its fields set at once (what FTState(...) sets, without the
        # object.__setattr__ calls of a frozen dataclass's __init__; tests/test_hal_fastpath.py)
        state = _new_object(FTState)
        state.__dict__.update(
            force=np.array(self._force, dtype=float),
            moment=np.array(self._moment, dtype=float),
            saturated=saturated,
            warning=warning,
            error=error,
            counter=self._counter,
            sample_cycle=self._sample_cycle,
            age_cycles=(self._cycle - self._sample_cycle) if received else -1,
            valid=received and not error and not self.timed_out and not self.stuck,
        )
        return state
