"""What the compiled search needs beyond numpy: numba's settings, a clock, growing arrays.

Compiled code is cached on disk beside its module (numba's ``cache=True``), so a process
loads it in about a second and compiles it only the first time on a machine.
"""

import functools

import numba
import numpy as np
from llvmlite import ir
from numba.core import cgutils
from numba.extending import intrinsic

jit = functools.partial(numba.njit, cache=True, nogil=True, error_model="numpy")


@intrinsic
def monotonic_s(typingctx):
    """clock_gettime(CLOCK_MONOTONIC) in seconds: time.perf_counter's clock on Linux."""
    def codegen(context, builder, signature, args):
        i32, i64, f64 = ir.IntType(32), ir.IntType(64), ir.DoubleType()
        spec_type = ir.LiteralStructType([i64, i64])
        clock = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(i32, [i32, spec_type.as_pointer()]), "clock_gettime")
        spec = cgutils.alloca_once(builder, spec_type)
        builder.call(clock, [ir.Constant(i32, 1), spec])
        seconds = builder.sitofp(builder.load(cgutils.gep_inbounds(builder, spec, 0, 0)), f64)
        nanos = builder.sitofp(builder.load(cgutils.gep_inbounds(builder, spec, 0, 1)), f64)
        return builder.fadd(seconds, builder.fmul(nanos, ir.Constant(f64, 1e-9)))
    return numba.types.float64(), codegen


@jit
def grow(a, n):
    """a with room for at least n rows along its first axis (doubling: amortised O(1))."""
    if n <= a.shape[0]:
        return a
    bigger = np.empty((2 * n,) + a.shape[1:], a.dtype)
    bigger[:a.shape[0]] = a
    return bigger
