"""One process-wide Python logger behind fmpy's native logger proxy.

fmpy's proxy (`fmpy.logging.addLoggerProxy`) formats a printf-style message in C, as a C host
would, and then calls a single process-wide Python logger: the one registered last, for every
FMU instantiated with proxied callbacks, fmpy's own default callbacks included. A test helper
that registered its own logger and was then garbage-collected left that pointer dangling, and
the next FMU to log through the proxy crashed the process (a segfault in
`fmpy.simulate_fmu` -> fmi2ExitInitializationMode after the controller tests had run).

So the test helpers register one dispatcher, alive for the whole process, and route each of
their instances' messages by the callbacks' componentEnvironment (which the FMU passes back to
the logger); a message of any other instance goes to fmpy's default printer.
"""

import itertools
from ctypes import byref

from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, printLogMessage
from fmpy.logging import addLoggerProxy

_handlers = {}
_keys = itertools.count(1)


def _dispatch(environment, instance, status, category, message):
    handler = _handlers.get(environment, printLogMessage)
    handler(environment, instance, status, category, message)


_DISPATCHER = fmi2CallbackLoggerTYPE(_dispatch)


def route(callbacks: fmi2CallbackFunctions, handler) -> int:
    """Makes `callbacks` log through the proxy to `handler(env, instance, status, category,
    message)`; returns the key to `release` when the instance is freed."""
    key = next(_keys)
    _handlers[key] = handler
    callbacks.componentEnvironment = key
    callbacks.logger = _DISPATCHER
    addLoggerProxy(byref(callbacks))  # the proxy's one logger is the dispatcher again
    return key


def release(key: int) -> None:
    """Messages of a freed instance's key go to fmpy's default printer from now on."""
    _handlers.pop(key, None)
