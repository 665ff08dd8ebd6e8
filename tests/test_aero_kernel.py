"""The compiled linearisation (core/aero_kernel.py) against the numpy expressions.

Both evaluate the same elementwise expressions in the same order with IEEE arithmetic and
no contraction (numba ``fastmath`` off), so mean loads, A and B must be equal bit for bit
(NaN where the linearisation does not exist), on random flows with gradients, sections
with all three coefficients and slopes non-zero, and invalid rows.
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wakeflutter.core import aero, compiled
from wakeflutter.core.sections import Circular, ParkinsonSmithSquare, Tabulated

pytestmark = pytest.mark.skipif(not compiled.HAVE_NUMBA, reason="numba not installed")


def random_flow(rng, n):
    flow = {"phi_x": rng.uniform(0.2, 1.2, n), "phi_y": rng.normal(0, 0.2, n)}
    for key in ("dphi_x_dx", "dphi_x_dy", "dphi_y_dx", "dphi_y_dy"):
        flow[key] = rng.normal(0, 0.3, n)
    flow["phi_x"][:3] = [0.0, np.nan, 0.5]      # stagnant, outside, and a bad gradient
    flow["phi_y"][0] = 0.0
    flow["dphi_x_dy"][2] = np.inf
    return flow


def tabulated():
    alpha = np.linspace(-np.pi, np.pi, 73)
    return Tabulated(alpha, 1.1 + 0.3 * np.cos(2 * alpha), 0.4 * np.sin(2 * alpha),
                     0.05 * np.sin(alpha))


@settings(deadline=None, max_examples=40)
@given(seed=st.integers(0, 2**32 - 1), section=st.sampled_from(["circular", "square",
                                                                "table"]),
       radius=st.sampled_from([0.0, 0.013]), orientation=st.sampled_from([0.0, 0.3]))
def test_compiled_linearisation_is_the_numpy_one_bit_for_bit(seed, section, radius,
                                                             orientation):
    rng = np.random.default_rng(seed)
    n = 300     # above KERNEL_MIN_SIZE: the compiled path runs
    flow = random_flow(rng, n)
    sec = {"circular": Circular(1.2), "square": ParkinsonSmithSquare(),
           "table": tabulated()}[section]
    kw = dict(diameter=0.0281, wake_diameter=0.0281, orientation=orientation,
              rotation_radius=radius)
    fast = aero.linearise(flow, sec, **kw)
    with pytest.MonkeyPatch.context() as m:
        m.setattr(aero, "USE_KERNEL", False)
        ref = aero.linearise(flow, sec, **kw)
    for name in ("mean", "A", "B", "valid", "alpha"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(ref, name), err_msg=name)
    assert not fast.valid[:3].any() and np.isnan(fast.A[:3]).all()


def test_compiled_linearisation_keeps_batch_shapes():
    rng = np.random.default_rng(1)
    flow = {k: v.reshape(20, 15) for k, v in random_flow(rng, 300).items()}
    lin = aero.linearise(flow, Circular(1.2), diameter=0.0281, wake_diameter=0.0281)
    assert lin.A.shape == (20, 15, 3, 3) and lin.mean.shape == (20, 15, 3)
