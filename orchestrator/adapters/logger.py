"""FMU log messages -> Python logging (``orchestrator.fmu.<instance>``), through
fmpy's C logger proxy.

fmpy's proxy formats an FMU's variadic log message in C and forwards it to ONE
process-wide Python target: the logger of the callbacks struct registered last. So
the orchestrator keeps one logger for the life of the process (a per-run callback,
freed after the run, crashed any later FMU that logged through the proxy), points the
proxy at it for a run, and gives fmpy's console printer back afterwards.
"""
from __future__ import annotations

import logging
from ctypes import byref

import fmpy
from fmpy import fmi2

log = logging.getLogger(__name__)

#: FMI status codes -> Python logging levels, and their names.
LOG_LEVELS = {0: logging.DEBUG, 1: logging.WARNING, 2: logging.WARNING, 3: logging.ERROR,
              4: logging.CRITICAL, 5: logging.INFO}
STATUS_NAMES = {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal", 5: "Pending"}


class FmuLogs:
    """One FMI 2.0 callbacks struct whose logger forwards to Python logging as
    ``orchestrator.fmu.<instance>``; remembers each instance's last error message."""

    def __init__(self):
        self.last_error: dict[str, str] = {}
        self._logger_fn = fmi2.fmi2CallbackLoggerTYPE(self.log_message)
        callbacks = fmi2.fmi2CallbackFunctions()
        callbacks.logger = self._logger_fn
        callbacks.allocateMemory = fmi2.fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
        callbacks.freeMemory = fmi2.fmi2CallbackFreeMemoryTYPE(fmpy.free)
        self.callbacks = callbacks
        proxy = logger_proxy()
        if proxy is not None:  # formats the variadic message in C (fmpy's proxy)
            proxy(byref(callbacks))

    def activate(self) -> None:
        """Point fmpy's process-wide proxy target at this logger (for a run)."""
        point_proxy_at(self._logger_fn)

    def log_message(self, env, instance_name, status, category, message) -> None:
        """The FMI logger callback (bytes in, as fmpy passes them)."""
        name = instance_name.decode("utf-8", "replace") if instance_name else "?"
        text = message.decode("utf-8", "replace") if message else ""
        cat = category.decode("utf-8", "replace") if category else ""
        if status >= 3:
            self.last_error[name] = text
        logging.getLogger(f"orchestrator.fmu.{name}").log(
            LOG_LEVELS.get(status, logging.INFO), "[%s] %s", cat or STATUS_NAMES.get(status, status), text)


def logger_proxy():
    """fmpy's ``addLoggerProxy``, or None on a platform without the proxy library."""
    try:
        from fmpy.logging import addLoggerProxy
        return addLoggerProxy
    except Exception as e:  # pragma: no cover - platform without the proxy library
        log.debug("fmpy logger proxy unavailable: %s", e)
        return None


def point_proxy_at(logger_fn) -> None:
    """Make ``logger_fn`` (which must stay alive) the proxy's target, by registering a
    throw-away callbacks struct with it, without wrapping a proxy twice."""
    proxy = logger_proxy()
    if proxy is not None:
        throwaway = fmi2.fmi2CallbackFunctions()
        throwaway.logger = logger_fn
        proxy(byref(throwaway))


#: fmpy's own console logger, kept alive for the life of the process.
_PRINT_LOGGER = fmi2.fmi2CallbackLoggerTYPE(fmpy.fmi1.printLogMessage)
_PROCESS_LOGS: "FmuLogs | None" = None


def restore_default_fmu_logger() -> None:
    """Give FMUs that log through fmpy's default callbacks fmpy's console printing
    back (after a run, or after anything that registered a temporary logger, such as
    ``fmpy.simulate_fmu(logger=...)``, whose callback is freed when it returns)."""
    point_proxy_at(_PRINT_LOGGER)


def fmu_logs() -> FmuLogs:
    """The process-wide FMU logger (created on first use, never freed)."""
    global _PROCESS_LOGS
    if _PROCESS_LOGS is None:
        _PROCESS_LOGS = FmuLogs()
    return _PROCESS_LOGS
