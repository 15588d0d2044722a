"""Borrowed array views for the engine's per-sample code: same memory, no reference counting.

Every numba array carries a pointer to its reference count, and the compiled code increments
and decrements it (atomically) whenever an array is bound to a new name: at each call that
passes it, each row view (``work[1]``) and each inlined function's arguments. The engine's
per-sample body passes some twenty buffers, so before this module a sample spent most of its
time (about 0.8 of 1.1 us, measured with ``benchmarks/bench_floor.py``) on those atomic
operations, not on arithmetic.

:func:`borrow` returns a view of the same memory whose reference-count pointer is null, so
numba's increments and decrements of it compile to nothing. The view does not keep the memory
alive: the caller keeps the owning array alive for as long as the view is used (the engine
calls :func:`keep_alive` on its buffers after the loop; the caller owns the arguments).
Nothing is copied and no arithmetic changes.
"""

from numba import carray, njit, types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["borrow", "keep_alive", "stack_buffer"]


@intrinsic
def _data_pointer(typingctx, arr):
    """The data pointer of a C-contiguous array."""
    if not isinstance(arr, types.Array) or arr.layout != "C":
        return None
    sig = types.CPointer(arr.dtype)(arr)

    def codegen(context, builder, signature, args):
        return context.make_array(signature.args[0])(context, builder, args[0]).data

    return sig, codegen


@njit(cache=True)
def borrow(arr):
    """A view of ``arr`` (C-contiguous) without reference counting; see the module doc.

    From Python (the engine's Python-level loop) it is the identity. A plain compiled
    function, not a numba-level inline: LLVM inlines it, and the null reference-count pointer
    then folds away (the per-sample time is the same either way).
    """
    return carray(_data_pointer(arr), arr.shape)


@njit
def keep_alive(arrays):
    """Use the tuple ``arrays`` at this point, so the caller does not release them earlier."""
    return len(arrays)


@intrinsic
def _stack_pointer(typingctx, size):
    """A pointer to ``size`` float64 on the calling function's stack (``size`` a literal)."""
    if not isinstance(size, types.IntegerLiteral):
        return None
    n = size.literal_value
    sig = types.CPointer(types.float64)(size)

    def codegen(context, builder, signature, args):
        return cgutils.alloca_once(builder, context.get_value_type(types.float64), size=n)

    return sig, codegen


@njit(inline="always")
def stack_buffer(size):
    """A scratch float64 vector of ``size`` (a compile-time constant) on the stack of the
    compiled function that calls it: no allocation, no reference count. It lives as long as
    that call; never return it or store it. Compiled code only."""
    return carray(_stack_pointer(size), size)
