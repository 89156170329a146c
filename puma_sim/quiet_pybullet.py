"""pybullet, imported without its "pybullet build time: ..." line.

The C extension prints that line on import, to file descriptor 2 (stderr) from C, which a
Python-level redirect does not catch, before every command's own output, even --help. The
project's modules import pybullet through here (puma_sim.world), so it is silenced in one place:
descriptor 2 points at /dev/null during the import only, and is put back whatever the import does
(an import error is still raised, with its message).
"""
import os
import sys


def _flush_c_stdio():
    try:
        import ctypes
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


def _import_quietly():
    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, 2)
        finally:
            os.close(devnull)
        import pybullet
    finally:
        _flush_c_stdio()
        os.dup2(saved, 2)
        os.close(saved)
    return pybullet


pybullet = _import_quietly()
