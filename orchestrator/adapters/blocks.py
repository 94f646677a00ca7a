"""What every FMI adapter shares: ctypes value blocks over the exchange buffers,
turning an FMI status into a log line or a :class:`SimulationError`, and the FMI
functions a compiled engine calls directly (:class:`FmiCalls`)."""
from __future__ import annotations

import ctypes
import logging
from ctypes import c_uint
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..errors import SimulationError
from .logger import STATUS_NAMES, FmuLogs


class Block:
    """Value references and a ctypes value array for one kind of one component."""

    def __init__(self, vrs: list[int], values):
        self.n = len(vrs)
        self.vr = (c_uint * max(1, self.n))(*vrs)
        self.values = values


def buffer_view(buffer: np.ndarray, start: int, n: int, ctype):
    """ctypes array sharing memory with buffer[start:start+n]: an FMI get call into it
    writes straight into the exchange buffer."""
    return (ctype * max(1, n)).from_buffer(buffer, start * buffer.itemsize) if n else (ctype * 1)()


def output_block(buffer: np.ndarray, start: int, vrs: list[int], ctype) -> Block:
    """A block for values read from the FMU into buffer[start:start+n]. Where ``ctype``
    is the buffer's element type its values array is that memory (:func:`buffer_view`)
    and ``copy`` is None; otherwise (fmi3Boolean is a C bool, the buffer int32) it has
    its own array, and ``copy`` is (buffer[start:start+n], numpy view of the array), to
    copy after each get call."""
    n = len(vrs)
    if np.dtype(ctype) == buffer.dtype:
        block = Block(vrs, buffer_view(buffer, start, n, ctype))
        block.copy = None
    else:
        block = Block(vrs, (ctype * max(1, n))())
        block.copy = (buffer[start:start + n], np.ctypeslib.as_array(block.values)[:n])
    return block


def input_block(vrs: list[int], slots: list[int], ctype) -> Block:
    """A block for inputs: its own value array (viewed by numpy as ``view``) and the
    source slots to gather from (``src``, one ``numpy.take`` per step)."""
    values = (ctype * max(1, len(vrs)))()
    block = Block(vrs, values)
    block.src = np.array(slots, dtype=np.intp)
    block.view = np.ctypeslib.as_array(values)[: len(vrs)]
    return block


def check_status(name: str, logs: FmuLogs | None, status: int, call: str, t: float,
                 variable: str | None = None) -> None:
    """OK passes; Warning is logged; anything worse raises SimulationError with the
    FMU's last error message (and ``variable``, the one a refused set call names)."""
    if status == 0:
        return
    if status == 1:
        logging.getLogger(f"orchestrator.fmu.{name}").warning("%s returned Warning at t = %g s", call, t)
        return
    detail = logs.last_error.get(name, "") if logs is not None else ""
    raise SimulationError(name, call, t, f"returned {STATUS_NAMES.get(status, status)}"
                          + (f": {detail}" if detail else ""), variable)


def function_address(function) -> int:
    """The C address of one of fmpy's ctypes function objects."""
    return ctypes.cast(function, ctypes.c_void_p).value


@dataclass
class FmiCalls:
    """What an engine outside Python needs to step one Co-Simulation instance with the
    FMU's own functions: the instance pointer and the addresses of its doStep and of
    its set and get function of each value kind (``real``, ``integer``, ``boolean``:
    fmi2SetReal... or fmi3SetFloat64, fmi3SetInt32, fmi3SetBoolean), and ``check``,
    which turns a status of one of those calls into the Python engine's log line or
    :class:`SimulationError` (with the FMU's last error message)."""

    name: str
    fmi_version: int
    instance: int
    do_step: int
    setters: dict[str, int]
    getters: dict[str, int]
    check: Callable[[int, str, float], None]
