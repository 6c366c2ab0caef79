"""Arithmetic shared by the compiled planner kernels (``_nf_kernels``, ``_sf_kernels``).

numpy-compatible building blocks for numba's nopython mode, so that a kernel repeats numpy's
operations closely enough to give the same floats on the development machines:

* :func:`fma`: ``a b + c`` with one rounding (``llvm.fma.f64``; a software fallback where the
  CPU has no FMA), as OpenBLAS' dgemm kernels and numpy's SIMD complex loops compute products;
* :func:`pairwise`: numpy's pairwise summation (``np.add.reduce``), written without recursion
  (a recursive numba function segfaulted when loaded from the on-disk cache).

``JIT`` is the one decorator of every planner kernel: cached on disk, no GIL, numpy's error
model (division by zero gives inf/nan, no exception), no fastmath. numba's cache tracks each
kernel's own source file only: after editing this module, clear the ``__pycache__/*.nbi|nbc``
files of the kernel modules (a fresh checkout has none).
"""

from __future__ import annotations

import numba
import numpy as np
from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic

JIT = numba.njit(cache=True, nogil=True, error_model="numpy")


@intrinsic
def fma(typingctx, a, b, c):
    """``a b + c`` with one rounding (``llvm.fma.f64``)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        d = ir.DoubleType()
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(d, [d, d, d]), "llvm.fma.f64")
        return builder.call(fn, args)

    return sig, codegen


@JIT
def pairwise_block(a: np.ndarray, lo: int, n: int) -> float:
    """numpy's pairwise summation of ``a[lo:lo + n]`` for ``n <= 128`` (8 accumulators)."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r0 = a[lo]
    r1 = a[lo + 1]
    r2 = a[lo + 2]
    r3 = a[lo + 3]
    r4 = a[lo + 4]
    r5 = a[lo + 5]
    r6 = a[lo + 6]
    r7 = a[lo + 7]
    i = 8
    end = n - (n % 8)
    while i < end:
        j = lo + i
        r0 += a[j]
        r1 += a[j + 1]
        r2 += a[j + 2]
        r3 += a[j + 3]
        r4 += a[j + 4]
        r5 += a[j + 5]
        r6 += a[j + 6]
        r7 += a[j + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@JIT
def pairwise(a: np.ndarray, n: int) -> float:
    """``np.add.reduce(a[:n])``: blocks of <= 128 added as a tree, split at ``n // 2`` rounded
    down to a multiple of 8, with an explicit stack instead of recursion."""
    if n <= 128:
        return 0.0 + pairwise_block(a, 0, n)
    los = np.empty(64, dtype=np.int64)
    ns = np.empty(64, dtype=np.int64)
    phase = np.zeros(64, dtype=np.int64)
    left = np.empty(64)
    top = 0
    los[0] = 0
    ns[0] = n
    while True:
        lo = los[top]
        nn = ns[top]
        if nn > 128:  # descend into the left half
            phase[top] = 1
            h = nn // 2
            h -= h % 8
            los[top + 1] = lo
            ns[top + 1] = h
            top += 1
            continue
        ret = pairwise_block(a, lo, nn)
        top -= 1
        while top >= 0 and phase[top] == 2:  # right half done: combine, go up
            ret = left[top] + ret
            top -= 1
        if top < 0:
            return 0.0 + ret
        left[top] = ret  # left half done: the right half next
        phase[top] = 2
        h = ns[top] // 2
        h -= h % 8
        los[top + 1] = los[top] + h
        ns[top + 1] = ns[top] - h
        top += 1
