"""Imported by the local pools' fork server before it forks any worker (trainbridge_ros/fork_server.PRELOAD):
the package's modules come with the import, and the warm-up the parent named in WARM_UP_VAR runs here, once.

A warm-up that fails is not fatal here: the server must start, and each case then meets the same error and
records it (a worker loads or compiles the kernels at its first case, as a spawned one did).

Then the collector is frozen: what the server holds now lives as long as it does, so neither the server's exit
(when the parent has gone: its interpreter teardown took 0.6 s, and a caller reading the parent's output waits
for it, as the server shares that stream) nor the workers' collections traverse it.
"""

import gc
import importlib
import os

from ..fork_server import WARM_UP_VAR

_name = os.environ.get(WARM_UP_VAR, "")
if _name:
    _module, _, _function = _name.partition(":")
    try:
        getattr(importlib.import_module(_module), _function)()
    except Exception:  # noqa: BLE001, S110 - see the module docstring
        pass
gc.freeze()
