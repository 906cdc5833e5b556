"""The exhaustive half of the resolver kernel's error bound: every float32 ``t`` in [0, 1], every branch.

:func:`deixis.model.kernel.atan2_f32` reduces ``atan2(y, x)`` to ``t = min(|x|, |y|) / max(|x|, |y|)``
in ``[0, 1]`` and a polynomial, then subtracts from ``pi/2`` (``|y| > |x|``) and from ``pi`` (``x < 0``).
Given the float32 ``t`` the rest is deterministic, so evaluating it at every float32 ``t`` in ``[0, 1]``
(1,065,353,217 values) through each branch bounds its error exactly; the module docstring of
:mod:`deixis.model.kernel` adds the two roundings before ``t`` (the inputs', ``u``, and the quotient's,
``u/2``). Branches, as ``(y, x)``:

* ``(t, 1)``: ``atan(t)``; ``(1, t)``: ``pi/2 - atan(t)`` (the right half-plane, what the kernel uses);
* ``(t, -1)``: ``pi - atan(t)``; ``(1, -t)``: ``pi/2 + atan(t)`` (the left half-plane).

It prints the largest error of each against float64 ``atan`` and what :data:`POLYNOMIAL_ERROR` and
:data:`LEFT_EXTRA` in :mod:`deixis.model.kernel` must be at least. About a minute on one core::

    .venv/bin/python scripts/atan_bound.py
"""

from __future__ import annotations

import argparse
import math

import numpy as np


def main() -> None:
    """Evaluate every float32 ``t`` in [0, 1] through the four branches and print the largest errors."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--chunk", type=int, default=1 << 24, help="values per batch (memory)")
    args = parser.parse_args()

    from deixis.model import kernel

    last = int(np.array(1.0, dtype=np.float32).view(np.uint32))  # the bit pattern of 1.0f
    worst = {"(t, 1)": 0.0, "(1, t)": 0.0, "(t, -1)": 0.0, "(1, -t)": 0.0}
    for start in range(0, last + 1, args.chunk):
        bits = np.arange(start, min(start + args.chunk, last + 1), dtype=np.uint32)
        t32 = bits.view(np.float32)
        t = t32.astype(np.float64)
        exact = np.arctan(t)
        one = np.ones_like(t32)
        cases = {
            "(t, 1)": (kernel.atan2_f32(t32, one), exact),
            "(1, t)": (kernel.atan2_f32(one, t32), math.pi / 2 - exact),
            "(t, -1)": (kernel.atan2_f32(t32, -one), math.pi - exact),
            "(1, -t)": (kernel.atan2_f32(one, -t32), math.pi / 2 + exact),
        }
        for name, (got, want) in cases.items():
            worst[name] = max(worst[name], float(np.max(np.abs(got.astype(np.float64) - want))))
    for name, err in worst.items():
        print(f"{name:8s} max error {err:.4e} rad")
    right = max(worst["(t, 1)"], worst["(1, t)"])
    left = max(worst["(t, -1)"], worst["(1, -t)"])
    print(f"POLYNOMIAL_ERROR >= {right:.4e}; LEFT_EXTRA >= {max(0.0, left - right):.4e}")
    print(f"in the kernel: POLYNOMIAL_ERROR = {kernel.POLYNOMIAL_ERROR:.4e}, ", end="")
    print(f"LEFT_EXTRA = {kernel.LEFT_EXTRA:.4e}")


if __name__ == "__main__":
    main()
