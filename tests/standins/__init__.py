"""Stand-in vendor libraries for the driver tests, built from C with the machine's compiler (see build())."""

from __future__ import annotations

import ctypes
import shutil
import subprocess
from pathlib import Path

HERE = Path(__file__).parent


def build(out: Path) -> dict[str, Path]:
    """Compile the stand-ins into ``out``; returns {"s826": path, "atc3dg": path}."""
    cc = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    if cc is None:
        raise RuntimeError("a C compiler (cc, gcc or clang) is needed to build the stand-in vendor libraries")
    libs = {}
    for key, src, name in (("s826", "fake826.c", "lib826_64.so"), ("atc3dg", "fakeatc3dg.c", "libATC3DG64.so")):
        target = out / name
        subprocess.run([cc, "-shared", "-fPIC", "-O1", "-Wall", "-Wextra", "-Werror", "-o", str(target),
                        str(HERE / src)], check=True, capture_output=True, text=True)
        libs[key] = target
    return libs


class Control:
    """The stand-in's own control functions (log, error injection, state), through ctypes."""

    def __init__(self, path: Path, prefix: str) -> None:
        self.lib = ctypes.CDLL(str(path))
        self.prefix = prefix
        self.fn = lambda name: getattr(self.lib, f"{prefix}_{name}")
        self.fn("fail").argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_int, ctypes.c_int]

    def calls(self) -> list[str]:
        buf = ctypes.create_string_buffer(1 << 22)
        self.fn("log")(buf, len(buf))
        return buf.value.decode().splitlines()

    def clear_log(self) -> None:
        self.fn("clear_log")()

    def fail(self, name: str, code: int, after: int = 0, sticky: bool = False) -> None:
        """Make the ``after``+1-th next call of ``name`` return ``code`` (and every later one if sticky)."""
        self.fn("fail")(name.encode(), code, after, int(sticky))
