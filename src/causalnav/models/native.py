"""The one mechanism the hand-written C++ kernels share: build at first use, cache, load.

Each kernel (:mod:`causalnav.models.cells.ltc_kernel`, :mod:`causalnav.models.keypoint_kernel`)
is plain C++17 with no torch headers, exported with C linkage and loaded with ``ctypes``. A
:class:`NativeLibrary` compiles its source with the system C++ compiler (``$CXX``, else ``c++``
or ``g++``) once per process, under a lock, into
``$CAUSALNAV_CACHE_DIR/<directory>/lib<stem>_<key>.so`` (default cache root
``$XDG_CACHE_HOME/causalnav`` or ``~/.cache/causalnav``), where ``key`` hashes the source, the
compiler, the flags and the platform; the library is written beside the target and moved there
with an atomic ``os.replace``, so concurrent builders never load a partial file. Where it cannot
be built (no compiler, a failed compile, a library that does not load) one ``RuntimeWarning``
says why, :meth:`NativeLibrary.get` returns None and :meth:`NativeLibrary.available` is False:
the caller takes its PyTorch path.

:data:`PRELUDE` is C++ both sources paste in: the vectorisable float32 ``exp_f32``.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
import threading
import warnings
from collections.abc import Callable
from pathlib import Path

__all__ = ["FLAGS", "PRELUDE", "NativeLibrary", "cache_dir"]

# -fno-math-errno / -fno-trapping-math / -fopenmp-simd let the lane loops vectorise; none of
# them changes results (no -ffast-math: it would reorder sums and drop NaN/inf semantics).
FLAGS = (
    "-O3", "-std=c++17", "-shared", "-fPIC", "-pthread",
    "-fno-math-errno", "-fno-trapping-math", "-fopenmp-simd",
)  # fmt: skip

PRELUDE = r"""
#include <cstdint>
#include <cstring>

// exp for float32 in plain arithmetic, so that the lane loops vectorise (libm's expf does
// not): Cody-Waite reduction x = n ln2 + r, |r| <= ln2/2, and Cephes' expf polynomial for e^r.
// Max relative error 8e-8 on [-87, 88.3]. Below, inputs are clamped to -87; from 88.4 on the
// result is +inf, so a sigmoid 1 / (1 + exp(-z)) gives exactly 0 instead of a denormal (which
// would slow every later multiply). NaN stays NaN.
static inline __attribute__((always_inline)) float exp_f32(float x) {
  x = x < -87.0f ? -87.0f : x;
  x = x > 89.0f ? 89.0f : x;
  const int32_t n = int32_t(x * 1.44269504088896341f + 128.5f) - 128;  // round(x / ln2)
  const float fn = float(n);
  const float r = (x - fn * 0.693359375f) - fn * -2.12194440e-4f;
  float p = 1.9875691500e-4f;
  p = p * r + 1.3981999507e-3f;
  p = p * r + 8.3334519073e-3f;
  p = p * r + 4.1665795894e-2f;
  p = p * r + 1.6666665459e-1f;
  p = p * r + 5.0000001201e-1f;
  p = p * r * r + r + 1.0f;
  const int32_t bits = (n + 127) << 23;
  float scale;
  std::memcpy(&scale, &bits, sizeof(scale));
  return p * scale;
}
"""


def cache_dir() -> Path:
    """``$CAUSALNAV_CACHE_DIR``, else ``$XDG_CACHE_HOME/causalnav`` or ``~/.cache/causalnav``."""
    root = os.environ.get("CAUSALNAV_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "causalnav"
    )
    return Path(root)


class NativeLibrary:
    """A C++ source built into a shared library at first use and loaded with ``ctypes``.

    Args:
        stem: file names: ``<stem>.cpp`` and ``lib<stem>_<key>.so``.
        source: the C++ text.
        configure: sets the loaded library's ``restype``/``argtypes``.
        directory: the sub-folder of :func:`cache_dir` it is built into.
        label: names the kernel in errors ("compiling the <label> failed").
        fallback: the warning's text before ``": <reason>"`` when it cannot be built.
        stacklevel: the warning's ``stacklevel``, counted from :meth:`get` (a call through
            :meth:`available` is one frame deeper).
        flags: the compiler flags.
    """

    def __init__(self, stem: str, source: str, configure: Callable[[ctypes.CDLL], None], *,
                 directory: str, label: str, fallback: str, stacklevel: int = 3,
                 flags: tuple[str, ...] = FLAGS) -> None:
        self.stem, self.source, self.configure = stem, source, configure
        self.directory, self.label, self.fallback = directory, label, fallback
        self.stacklevel, self.flags = stacklevel, flags
        self._lock = threading.Lock()
        self._library: ctypes.CDLL | None = None
        self._load_error: str | None = None

    @property
    def error(self) -> str | None:
        """Why the library could not be built (None when it was, or has not been tried)."""
        return self._load_error

    def build(self) -> ctypes.CDLL:
        """Compile (unless cached) and load the library; RuntimeError/OSError when it cannot."""
        compiler = os.environ.get("CXX") or shutil.which("c++") or shutil.which("g++")
        if compiler is None:
            raise RuntimeError("no C++ compiler found (set CXX, or install g++)")
        key = hashlib.sha256("\n".join([self.source, compiler, *self.flags, platform.machine(),
                                        platform.system()]).encode()).hexdigest()[:16]
        target = cache_dir() / self.directory / f"lib{self.stem}_{key}.so"
        if not target.exists():
            target.parent.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
                source = Path(tmp) / f"{self.stem}.cpp"
                source.write_text(self.source)
                built = Path(tmp) / target.name
                try:
                    result = subprocess.run([compiler, *self.flags, str(source), "-o", str(built)],
                                            capture_output=True, text=True, check=False)
                except OSError as error:  # the compiler named by CXX is missing or not executable
                    raise RuntimeError(f"could not run the C++ compiler {compiler!r}: {error}") from error
                if result.returncode != 0:
                    raise RuntimeError(f"compiling the {self.label} failed:\n{result.stderr[-2000:]}")
                os.replace(built, target)  # atomic: concurrent builders never see a partial file
        lib = ctypes.CDLL(str(target))
        self.configure(lib)
        return lib

    def get(self) -> ctypes.CDLL | None:
        """The library, built once per process; None (after one warning) where it cannot be built."""
        if self._library is None and self._load_error is None:
            with self._lock:
                if self._library is None and self._load_error is None:
                    try:
                        self._library = self.build()
                    except (RuntimeError, OSError) as error:
                        self._load_error = str(error)
                        warnings.warn(f"{self.fallback}: {error}", RuntimeWarning,
                                      stacklevel=self.stacklevel)
        return self._library

    def loaded(self) -> ctypes.CDLL | None:
        """The library if :meth:`get` has loaded it, without trying to build it."""
        return self._library

    def available(self) -> bool:
        """True when the library is (or can be) built and loaded on this machine."""
        return self.get() is not None
