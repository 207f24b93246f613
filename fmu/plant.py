"""``Plant``: the vehicle plant FMU as a Python object, thin over fmpy's FMU2Slave/FMU3Slave.

The hot path (set_command, do_step, outputs) calls the FMU's C functions through the ctypes
handles fmpy loaded, with preallocated value-reference and value arrays: one fmiSetReal, one
fmiDoStep and one fmiGetReal per bench step.
"""

from __future__ import annotations

import ctypes
import math
import shutil
import tempfile
from collections import deque
from collections.abc import Mapping
from pathlib import Path
from types import TracebackType
from typing import Any

import fmpy
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.fmi3 import FMU3Slave

from core.errors import CanloopError
from core.types import VehiclePose
from fmu.build import ensure_fmu
from fmu.variables import BY_NAME, INPUTS, OUTPUTS, PARAMETERS, value_reference

_STATUS_LABELS = ("ok", "warning", "discard", "error", "fatal", "pending")
_MAX_KEPT_MESSAGES = 50
_TIME_VALUE_REFERENCE = 0


class PlantError(CanloopError):
    """An FMU call returned an error status; the message carries the FMU's log message."""


class PlantStateHandle:
    """An FMU state snapshot owned by a ``Plant`` (freed when the plant closes)."""

    __slots__ = ("_plant", "pointer")

    def __init__(self, plant: Plant, pointer: ctypes.c_void_p) -> None:
        self._plant = plant
        self.pointer = pointer


def _checked_parameters(
    parameters: Mapping[str, float | int | bool] | None,
) -> dict[str, float | int | bool]:
    """Parameter values converted to their FMI types; unknown names -> ValueError."""
    checked: dict[str, float | int | bool] = {}
    for name, value in (parameters or {}).items():
        if name not in BY_NAME:
            raise ValueError(f"unknown plant parameter {name!r}")
        if name not in PARAMETERS:
            raise ValueError(
                f"{name!r} is a plant {BY_NAME[name].causality}, not a parameter"
            )
        kind = BY_NAME[name].kind
        if kind == "Real":
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"plant parameter {name!r} must be a number, got {value!r}")
            checked[name] = float(value)  # NaN/inf go on: the FMU rejects them with its reason
        elif kind in ("Integer", "Enumeration"):
            if isinstance(value, bool) or not isinstance(value, int | float) or not (
                math.isfinite(value) and int(value) == value
            ):
                raise ValueError(f"plant parameter {name!r} must be an integer, got {value!r}")
            checked[name] = int(value)
        else:
            if not isinstance(value, bool | int) or value not in (0, 1):
                raise ValueError(f"plant parameter {name!r} must be a boolean, got {value!r}")
            checked[name] = bool(value)
    return checked


class Plant:
    """The vehicle plant FMU (FMI 2.0 or 3.0 co-simulation), initialized and ready to step.

    parameters: plant parameters by name (see fmu/variables.py); fmi_version: 2 or 3;
    fmu_path: an FMU file (default: the cached build, built on first use); start_time [s].
    """

    def __init__(
        self,
        parameters: Mapping[str, float | int | bool] | None = None,
        fmi_version: int = 2,
        fmu_path: Path | None = None,
        start_time: float = 0.0,
    ) -> None:
        if fmi_version not in (2, 3):
            raise ValueError(f"fmi_version must be 2 or 3, got {fmi_version!r}")
        if not math.isfinite(start_time):
            raise ValueError(f"start_time must be finite, got {start_time!r}")
        self._parameters = _checked_parameters(parameters)
        self.fmi_version = fmi_version
        self.start_time = float(start_time)
        self.time = self.start_time
        self.messages: deque[str] = deque(maxlen=_MAX_KEPT_MESSAGES)
        self._states: list[PlantStateHandle] = []
        self._closed = True

        path = Path(fmu_path) if fmu_path is not None else ensure_fmu(fmi_version)
        self._unzip_dir = tempfile.mkdtemp(prefix="canloop-plant-")
        try:
            fmpy.extract(str(path), self._unzip_dir)
            description = fmpy.read_model_description(self._unzip_dir)
            if description.fmiVersion != f"{fmi_version}.0":
                raise ValueError(
                    f"{path} is an FMI {description.fmiVersion} FMU, not {fmi_version}.0"
                )
            slave_class = FMU2Slave if fmi_version == 2 else FMU3Slave
            guid = description.guid if fmi_version == 2 else description.instantiationToken
            self._slave: Any = slave_class(
                guid=guid,
                unzipDirectory=self._unzip_dir,
                modelIdentifier=description.coSimulation.modelIdentifier,
                instanceName="plant",
            )
            self._instantiate()
        except BaseException:
            shutil.rmtree(self._unzip_dir, ignore_errors=True)
            raise
        self._closed = False

        self._output_names = OUTPUTS
        self._output_vrs = (ctypes.c_uint * len(OUTPUTS))(*map(value_reference, OUTPUTS))
        self._output_values = (ctypes.c_double * len(OUTPUTS))()
        self._index = {name: i for i, name in enumerate(OUTPUTS)}
        self._input_vrs = (ctypes.c_uint * len(INPUTS))(
            value_reference("steering_cmd"), value_reference("speed_cmd")
        )
        self._input_values = (ctypes.c_double * len(INPUTS))()
        self._time_vr = (ctypes.c_uint * 1)(_TIME_VALUE_REFERENCE)
        self._time_value = (ctypes.c_double * 1)()
        self._bind_hot_path()
        self._initialize()

    # ------------------------------------------------------------------ setup

    def _log(self, status: int, category: bytes | None, message: bytes | None) -> None:
        label = _STATUS_LABELS[status] if 0 <= status < len(_STATUS_LABELS) else str(status)
        text = (message or b"").decode("utf-8", "replace")
        self.messages.append(f"[{label}] {text}")

    def _instantiate(self) -> None:
        if self.fmi_version == 2:
            callbacks = fmi2CallbackFunctions()
            callbacks.logger = fmi2CallbackLoggerTYPE(
                lambda env, name, status, category, message: self._log(status, category, message)
            )
            from fmpy.logging import addLoggerProxy

            addLoggerProxy(ctypes.byref(callbacks))
            self._callbacks = callbacks  # keep the ctypes callbacks alive
            self._guarded(lambda: self._slave.instantiate(callbacks=callbacks), "instantiate")
        else:
            self._guarded(
                lambda: self._slave.instantiate(
                    logMessage=lambda env, status, category, message: self._log(
                        status, category, message
                    )
                ),
                "instantiate",
            )

    def _bind_hot_path(self) -> None:
        functions = self._slave._functions
        component = self._slave.component
        prefix = "fmi2" if self.fmi_version == 2 else "fmi3"
        self._component = component
        self._c_set_real = functions[f"{prefix}SetReal" if prefix == "fmi2" else "fmi3SetFloat64"]
        self._c_get_real = functions[f"{prefix}GetReal" if prefix == "fmi2" else "fmi3GetFloat64"]
        self._c_do_step = functions[f"{prefix}DoStep"]
        if self.fmi_version == 3:
            self._flags = [ctypes.c_bool() for _ in range(3)]
            self._last_time = ctypes.c_double()
            self._step_refs = (*map(ctypes.byref, self._flags), ctypes.byref(self._last_time))

    def _guarded(self, call: Any, what: str) -> Any:
        """Run an fmpy call; turn an error status into PlantError with the FMU's message."""
        self.messages.clear()
        try:
            return call()
        except Exception as error:
            raise PlantError(self._describe(what, str(error))) from error

    def _describe(self, what: str, fallback: str) -> str:
        detail = "; ".join(self.messages) if self.messages else fallback
        return f"plant FMU {what} failed: {detail}"

    def _check(self, status: int, what: str) -> None:
        if status > 1:  # worse than fmiWarning
            message = self._describe(what, f"status {_STATUS_LABELS[min(status, 5)]}")
            self.messages.clear()
            raise PlantError(message)

    def _initialize(self) -> None:
        slave = self._slave
        if self.fmi_version == 2:
            self._guarded(lambda: slave.setupExperiment(startTime=self.start_time), "setup")
            self._guarded(slave.enterInitializationMode, "enterInitializationMode")
        else:
            self._guarded(
                lambda: slave.enterInitializationMode(startTime=self.start_time),
                "enterInitializationMode",
            )
        self._set_parameters()
        self._guarded(slave.exitInitializationMode, "exitInitializationMode")
        self.time = self.start_time

    def _set_parameters(self) -> None:
        slave = self._slave
        for name, value in self._parameters.items():
            vr = [value_reference(name)]
            kind = BY_NAME[name].kind
            if kind == "Real":
                setter = slave.setReal if self.fmi_version == 2 else slave.setFloat64
            elif kind == "Integer":
                setter = slave.setInteger if self.fmi_version == 2 else slave.setInt32
            elif kind == "Enumeration":  # FMI 3.0 accesses enumerations as Int64
                setter = slave.setInteger if self.fmi_version == 2 else slave.setInt64
            else:
                setter = slave.setBoolean
            self._guarded(lambda s=setter, r=vr, v=value: s(r, [v]), f"setting {name}")

    # ------------------------------------------------------------------ hot path

    def set_command(self, steering_angle: float, speed: float) -> None:
        """Set the commanded steering angle [rad] and speed [m/s] (held over the next steps)."""
        self._input_values[0] = steering_angle
        self._input_values[1] = speed
        if self.fmi_version == 2:
            status = self._c_set_real(self._component, self._input_vrs, 2, self._input_values)
        else:
            status = self._c_set_real(self._component, self._input_vrs, 2, self._input_values, 2)
        self._check(status, "set_command")

    def do_step(self, dt: float) -> None:
        """Advance the plant by dt [s]; raises PlantError on a non-OK status."""
        if self.fmi_version == 2:
            status = self._c_do_step(self._component, self.time, dt, 1)
        else:
            status = self._c_do_step(self._component, self.time, dt, True, *self._step_refs)
        self._check(status, "do_step")
        self.time += dt

    def _read_outputs(self) -> ctypes.Array[ctypes.c_double]:
        n = len(self._output_names)
        if self.fmi_version == 2:
            status = self._c_get_real(self._component, self._output_vrs, n, self._output_values)
        else:
            status = self._c_get_real(self._component, self._output_vrs, n, self._output_values, n)
        self._check(status, "reading outputs")
        return self._output_values

    def outputs(self) -> dict[str, float]:
        """All outputs by name (one fmiGetReal call)."""
        return dict(zip(self._output_names, self._read_outputs(), strict=True))

    def measurement(self) -> VehiclePose:
        """Measured pose (with sensor noise) and the actual steering angle."""
        values = self._read_outputs()
        i = self._index
        return VehiclePose(
            x=values[i["x"]],
            y=values[i["y"]],
            yaw=values[i["yaw"]],
            speed=values[i["speed"]],
            yaw_rate=values[i["yaw_rate"]],
            steering_angle=values[i["steering_angle"]],
        )

    def truth(self) -> VehiclePose:
        """Noise-free pose and the actual steering angle."""
        values = self._read_outputs()
        i = self._index
        return VehiclePose(
            x=values[i["x_true"]],
            y=values[i["y_true"]],
            yaw=values[i["yaw_true"]],
            speed=values[i["speed_true"]],
            yaw_rate=values[i["yaw_rate_true"]],
            steering_angle=values[i["steering_angle"]],
        )

    # ------------------------------------------------------------------ FMU state

    def _sync_time(self) -> None:
        if self.fmi_version == 2:
            status = self._c_get_real(self._component, self._time_vr, 1, self._time_value)
        else:
            status = self._c_get_real(self._component, self._time_vr, 1, self._time_value, 1)
        self._check(status, "reading time")
        self.time = self._time_value[0]

    def get_state(self) -> PlantStateHandle:
        """Snapshot of the complete plant state (continuous state, PRNG, inputs, time)."""
        pointer = self._guarded(self._slave.getFMUState, "getFMUState")
        handle = PlantStateHandle(self, pointer)
        self._states.append(handle)
        return handle

    def set_state(self, state: PlantStateHandle) -> None:
        """Rewind (or fast-forward) to a snapshot taken by ``get_state`` of this plant."""
        if not isinstance(state, PlantStateHandle) or state not in self._states:
            raise ValueError("set_state needs a state returned by this plant's get_state")
        self._guarded(lambda: self._slave.setFMUState(state.pointer), "setFMUState")
        self._sync_time()

    def free_state(self, state: PlantStateHandle) -> None:
        """Release a snapshot early (all are released by ``close``)."""
        if state in self._states:
            self._states.remove(state)
            self._guarded(lambda: self._slave.freeFMUState(state.pointer), "freeFMUState")

    def serialize_state(self) -> bytes:
        """The current plant state as bytes (valid for the same FMU build)."""
        handle = self.get_state()
        try:
            return self._guarded(
                lambda: self._slave.serializeFMUState(handle.pointer), "serializeFMUState"
            )
        finally:
            self.free_state(handle)

    def deserialize_state(self, data: bytes) -> None:
        """Restore a state produced by ``serialize_state``."""
        pointer = self._guarded(
            lambda: self._slave.deserializeFMUState(bytes(data)), "deserializeFMUState"
        )
        handle = PlantStateHandle(self, pointer)
        self._states.append(handle)
        try:
            self._guarded(lambda: self._slave.setFMUState(pointer), "setFMUState")
            self._sync_time()
        finally:
            self.free_state(handle)

    # ------------------------------------------------------------------ lifecycle

    def reset(self) -> None:
        """Back to the initial state with the same parameters (and the same seed)."""
        self._guarded(self._slave.reset, "reset")
        self._initialize()

    def close(self) -> None:
        """Free the FMU instance and its files (idempotent)."""
        if self._closed:
            return
        self._closed = True
        try:
            for handle in list(self._states):
                self.free_state(handle)
            self._slave.terminate()
        except Exception:  # terminating is best effort; the instance is freed regardless
            pass
        finally:
            self._slave.freeInstance()
            shutil.rmtree(self._unzip_dir, ignore_errors=True)

    def __enter__(self) -> Plant:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()

    def __del__(self) -> None:
        if not getattr(self, "_closed", True):
            self.close()
