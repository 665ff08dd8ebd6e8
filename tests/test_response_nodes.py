"""The batched response spectra of the speed-up (issue #18): the spanwise coherence
applied by a recursion along the strips, the spectra projected on the outputs, nodes of
several speeds in one batch. References: the coherence matrix exp(−r |Δz|) formed entry
by entry; the strips' 2P × 2P spectral matrix formed entry by entry from the Cholesky
factors (docs/theory.md (13.5)) and the frequency response by matrix inverse, node by
node; the Cholesky factor checked by its defining property L Lᴴ = S.
"""

import numpy as np

from wakeflutter.core import response as core
from wakeflutter.io.wake_spectra import LocalSpectra


def test_coherence_recursion_equals_the_matrix_product():
    rng = np.random.default_rng(7)
    n_nodes, p = 9, 7
    z = rng.uniform(0.0, 60.0, p)                 # unsorted, as strips need not be
    rate = np.concatenate([[0.0], rng.uniform(0.0, 2.0, n_nodes - 1)])
    coh = np.exp(-rate[:, None, None] * np.abs(z[:, None] - z[None, :]))  # (N, P, P)
    for x in (rng.normal(size=(n_nodes, 3, p)),
              rng.normal(size=(n_nodes, 3, p)) + 1j * rng.normal(size=(n_nodes, 3, p)),
              rng.normal(size=(n_nodes, 2, 4, p))):
        want = np.einsum("n...p,npq->n...q", x, coh)
        got = core.exponential_coherence_product(x, z, rate)
        assert got.shape == x.shape and got.dtype == x.dtype
        # sums of P terms of order 1 with factors ≤ 1: rounding only
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-13)
    # r = 0 is full coherence: every strip gets the sum
    np.testing.assert_allclose(core.exponential_coherence_product(x[:1], z, np.zeros(1)),
                               np.broadcast_to(x[:1].sum(-1, keepdims=True), x[:1].shape),
                               rtol=1e-13)


def _strip_matrix(l11, l21, l22, coh_u, coh_v):
    """The 2P × 2P spectral matrix of (u′_1..u′_P, v′_1..v′_P) of one node, entry by
    entry: S_{w_p w_q} = L_p diag(Coh_u(p, q), Coh_v(p, q)) L_qᴴ."""
    p = l11.size
    big = np.zeros((2 * p, 2 * p), dtype=complex)
    for i in range(p):
        for j in range(p):
            li = np.array([[l11[i], 0.0], [l21[i], l22[i]]])
            lj = np.array([[l11[j], 0.0], [l21[j], l22[j]]])
            blk = li @ np.diag([coh_u[i, j], coh_v[i, j]]) @ lj.conj().T
            for a in range(2):
                for b in range(2):
                    big[a * p + i, b * p + j] = blk[a, b]
    return big


def test_output_spectra_at_nodes_of_several_speeds_equal_the_double_sum():
    rng = np.random.default_rng(11)
    n, p, k = 4, 5, 2
    z = np.sort(rng.uniform(0.0, 50.0, p))
    mass = np.diag(rng.uniform(1.0, 2.0, n))
    f = np.array([0.05, 0.8, 1.3, 2.5, 0.8])            # nodes of different speeds
    v = np.array([3.0, 3.0, 7.0, 7.0, 12.0])
    damping = rng.normal(scale=0.1, size=(f.size, n, n)) + 0.3 * np.eye(n)
    stiffness = rng.normal(scale=2.0, size=(f.size, n, n)) + 40.0 * np.eye(n)
    outputs = rng.normal(size=(k, n))
    gains = [rng.normal(size=(n, p)), rng.normal(size=(n, p))]
    su, sv = rng.uniform(0.1, 2.0, (2, f.size, p))
    suv = np.sqrt(su * sv) * rng.uniform(0, 1, (f.size, p)) * np.exp(
        2j * np.pi * rng.uniform(size=(f.size, p)))          # |S_uv|² ≤ S_uu S_vv
    l11 = np.sqrt(su)
    l21 = suv / l11
    l22 = np.sqrt(sv - np.abs(l21) ** 2)
    decay_u, decay_v, q = 10.0, 6.0, 0.02
    rates = [decay_u * f / v, decay_v * f / v]
    rh = core.output_transfer(mass, damping, stiffness, f, outputs)
    z_u, z_v = (rh @ g for g in gains)
    got = core.output_psd_nodes([z_u * l11[:, None] + z_v * l21[:, None],
                                 z_v * l22[:, None]], [None, None], z, rates, q * v)
    gg = np.concatenate(gains, axis=1)                         # (n, 2P)
    for i in range(f.size):
        dz = np.abs(z[:, None] - z[None, :])
        big = _strip_matrix(l11[i], l21[i], l22[i], np.exp(-rates[0][i] * dz),
                            np.exp(-rates[1][i] * dz))
        s_q = (q * v[i]) ** 2 * gg @ big @ gg.T
        w = 2 * np.pi * f[i]
        h = np.linalg.inv(-w * w * mass + 1j * w * damping[i] + stiffness[i])
        want = outputs @ h @ s_q @ h.conj().T @ outputs.T
        np.testing.assert_allclose(got[i], want, rtol=1e-10,
                                   atol=1e-12 * np.abs(want).max())
    # free-stream form: one spectrum per component, the same at every strip
    s_c = [rng.uniform(0.1, 1.0, f.size), rng.uniform(0.1, 1.0, f.size)]
    got = core.output_psd_nodes([z_u, z_v], s_c, z, rates, q * v)
    for i in range(f.size):
        dz = np.abs(z[:, None] - z[None, :])
        s_q = (q * v[i]) ** 2 * sum(s[i] * g @ np.exp(-r[i] * dz) @ g.T
                                   for s, g, r in zip(s_c, gains, rates, strict=True))
        w = 2 * np.pi * f[i]
        h = np.linalg.inv(-w * w * mass + 1j * w * damping[i] + stiffness[i])
        np.testing.assert_allclose(got[i], outputs @ h @ s_q @ h.conj().T @ outputs.T,
                                   rtol=1e-10)


def test_local_spectra_cholesky_factors_their_matrix():
    rng = np.random.default_rng(3)
    kf, p = 12, 4
    n = np.linspace(0.0, 1.0, kf)
    su, sv = rng.uniform(0.0, 1.0, (2, kf, p))
    csd = np.sqrt(su * sv) * rng.uniform(0, 1, (kf, p)) * np.exp(
        2j * np.pi * rng.uniform(size=(kf, p)))
    spectra = LocalSpectra(n, su, sv, csd, diameter=0.03, source="test",
                           has_cross_spectrum=True)
    f = np.array([0.0, 0.5, 3.0, 20.0, 60.0])           # the last above the stored range
    v = np.array([2.0, 2.0, 5.0, 5.0, 1.0])
    l11, l21, l22 = spectra.cholesky(f, v)
    for i in range(f.size):
        want = spectra.matrix(f[i:i + 1], v[i])[0]          # (P, 2, 2), one speed
        low = np.zeros((p, 2, 2), dtype=complex)
        low[:, 0, 0], low[:, 1, 0], low[:, 1, 1] = l11[i], l21[i], l22[i]
        # the interpolated S_p is only positive semi-definite to rounding
        np.testing.assert_allclose(low @ low.conj().transpose(0, 2, 1), want,
                                   atol=1e-12 * np.abs(want).max() + 1e-300)
    assert np.all(l11[4] == 0) and np.all(l22[4] == 0)      # n = f D / V0 = 1.8 > 1
