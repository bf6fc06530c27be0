"""The MLP: backward against finite differences, the fast path against the general one,
optimisers against hand-written references, dtype kept."""

from __future__ import annotations

import numpy as np
import pytest

from navrl.agent import mlp

D, H, A, N = 5, 7, 4, 3


def _params(activation: str, dtype, seed: int = 0) -> dict:
    p = mlp.init_params(D, H, A, activation, np.random.default_rng(seed), dtype)
    # non-zero biases, so their gradients are exercised away from the symmetric start
    rng = np.random.default_rng(seed + 1)
    p["b1"][...] = rng.normal(0, 0.3, H)
    p["b2"][...] = rng.normal(0, 0.3, A)
    return p


def _loss64(params64: dict, x: np.ndarray, r: np.ndarray, activation: str) -> float:
    """L = sum(q * r): its gradient with respect to q is r, so backward(dq=r) must match."""
    q, _ = mlp.forward(params64, x, activation)
    return float(np.sum(q * r))


def _fd_grads(params: dict, x, r, activation: str, eps: float = 1e-6) -> dict:
    """Central differences, in float64 on a float64 copy of the (possibly float32) params."""
    p64 = {k: v.astype(np.float64) for k, v in params.items()}
    x64 = np.asarray(x, dtype=np.float64)
    out = {}
    for k, v in p64.items():
        g = np.zeros_like(v)
        for i in np.ndindex(v.shape):
            old = v[i]
            v[i] = old + eps
            lp = _loss64(p64, x64, r, activation)
            v[i] = old - eps
            lm = _loss64(p64, x64, r, activation)
            v[i] = old
            g[i] = (lp - lm) / (2 * eps)
        out[k] = g
    return out


# float64: central differences have O(eps^2) truncation and ~1e-10 rounding error, so 1e-6
# relative is a real check. float32: the analytic backward runs in float32 (unit roundoff
# 6e-8) with sums over at most 7 terms of O(1) values; the FD reference is float64 on the same
# (float32-representable) values, so the difference is float32 rounding only, < ~1e-5
# relative. 1e-4 leaves a margin while a wrong derivative (errors of O(1)) still fails.
@pytest.mark.parametrize("dtype,tol", [(np.float64, 1e-6), (np.float32, 1e-4)],
                         ids=["float64", "float32"])
@pytest.mark.parametrize("activation", mlp.ACTIVATIONS)
def test_backward_matches_finite_differences(activation, dtype, tol):
    params = _params(activation, dtype)
    rng = np.random.default_rng(2)
    x = rng.normal(size=(N, D)).astype(dtype)
    r = rng.normal(size=(N, A))
    _, cache = mlp.forward(params, x, activation)
    grads = mlp.backward(params, cache, r.astype(dtype))
    fd = _fd_grads(params, x, r, activation)
    for k in mlp.PARAM_KEYS:
        assert grads[k].dtype == dtype
        err = np.max(np.abs(grads[k] - fd[k])) / max(1e-3, np.max(np.abs(fd[k])))
        assert err < tol, f"{k}: relative error {err:.2e}"


@pytest.mark.parametrize("loss", ["squared", "huber"])
@pytest.mark.parametrize("activation", mlp.ACTIVATIONS)
def test_single_sample_fast_path_equals_general_path(activation, loss):
    rng = np.random.default_rng(3)
    fast = _params(activation, np.float64)
    general = mlp.copy_params(fast)
    lr = 0.1
    for step in range(10):
        x = rng.normal(size=D)
        a = int(rng.integers(A))
        target = float(rng.normal(scale=3.0))  # large errors exercise Huber's linear part
        q_fast, loss_fast = mlp.sgd_update_single(fast, x, a, target, lr, activation, loss)

        q, cache = mlp.forward(general, x[None, :], activation)
        lval, g = mlp.loss_and_grad(q[0, a], target, loss)
        dq = np.zeros((1, A))
        dq[0, a] = g
        mlp.SGD(lr).step(general, mlp.backward(general, cache, dq))

        assert abs(q_fast - q[0, a]) < 1e-12
        assert abs(loss_fast - float(lval)) < 1e-12
        for k in mlp.PARAM_KEYS:
            np.testing.assert_allclose(fast[k], general[k], rtol=0, atol=1e-12, err_msg=k)


def test_fast_path_touches_only_the_taken_action_column():
    p = _params("tanh", np.float64)
    before = mlp.copy_params(p)
    mlp.sgd_update_single(p, np.ones(D), 2, 5.0, 0.1, "tanh")
    others = [j for j in range(A) if j != 2]
    np.testing.assert_array_equal(p["W2"][:, others], before["W2"][:, others])
    np.testing.assert_array_equal(p["b2"][others], before["b2"][others])
    assert not np.array_equal(p["W2"][:, 2], before["W2"][:, 2])


def test_fast_path_with_precomputed_hidden_equals_without():
    p1 = _params("sigmoid", np.float64)
    p2 = mlp.copy_params(p1)
    x = np.linspace(-1, 1, D)
    _, cache = mlp.forward(p2, x, "sigmoid")
    r1 = mlp.sgd_update_single(p1, x, 1, 0.7, 0.05, "sigmoid")
    r2 = mlp.sgd_update_single(p2, x, 1, 0.7, 0.05, "sigmoid", hidden=cache["h"][0])
    assert r1 == r2
    for k in mlp.PARAM_KEYS:
        np.testing.assert_array_equal(p1[k], p2[k])


def test_forward_single_row_equals_batch_row():
    p = _params("relu", np.float64)
    x = np.random.default_rng(4).normal(size=(N, D))
    q_batch, _ = mlp.forward(p, x, "relu")
    q_one, _ = mlp.forward(p, x[1], "relu")
    assert q_one.shape == (A,)
    np.testing.assert_allclose(q_one, q_batch[1], rtol=1e-14)


@pytest.mark.parametrize("activation", mlp.ACTIVATIONS)
def test_forward_rows_is_the_network_of_eq_4(activation):
    # a slow reference in Python floats, one unit at a time: q_a = b2_a + sum_j W2_ja act(z_j)
    import math

    p = _params(activation, np.float64)
    x = np.random.default_rng(8).normal(size=(5, D))
    act = {"tanh": math.tanh, "relu": lambda z: max(z, 0.0),
           "sigmoid": lambda z: 1.0 / (1.0 + math.exp(-z))}[activation]
    for n, row in enumerate(x):
        h = [act(p["b1"][j] + sum(row[i] * p["W1"][i, j] for i in range(D))) for j in range(H)]
        q = [p["b2"][a] + sum(h[j] * p["W2"][j, a] for j in range(H)) for a in range(A)]
        np.testing.assert_allclose(mlp.forward_rows(p, x, activation)[n], q, rtol=1e-12)


@pytest.mark.determinism
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("shape", [(16, 32, 6), (83, 256, 7), (7, 20, 3)], ids=str)
def test_forward_rows_gives_a_row_the_same_bits_in_any_batch(shape, dtype):
    # the same row alone, among 1..300 others, at any place in the batch: one bit pattern
    n_in, n_hidden, n_out = shape
    rng = np.random.default_rng(11)
    p = mlp.init_params(n_in, n_hidden, n_out, "relu", rng, dtype)
    x = rng.normal(size=(300, n_in)).astype(dtype)
    whole = mlp.forward_rows(p, x, "relu")
    assert whole.dtype == dtype
    for b in (1, 2, 3, 5, 7, 63, 64, 65, 150):
        parts = [mlp.forward_rows(p, x[s:s + b], "relu") for s in range(0, 300, b)]
        np.testing.assert_array_equal(np.concatenate(parts), whole, err_msg=f"B={b}")
    order = rng.permutation(300)
    np.testing.assert_array_equal(mlp.forward_rows(p, x[order], "relu"), whole[order])
    view = np.asfortranarray(x)[1::2]  # another layout and alignment of the same rows
    np.testing.assert_array_equal(mlp.forward_rows(p, view, "relu"), whole[1::2])


def _grads(seed: int) -> dict:
    rng = np.random.default_rng(seed)
    return {"W1": rng.normal(size=(D, H)), "b1": rng.normal(size=H),
            "W2": rng.normal(size=(H, A)), "b2": rng.normal(size=A)}


def test_sgd_step_is_p_minus_lr_g():
    p = _params("tanh", np.float64)
    g = _grads(5)
    expected = {k: p[k] - 0.03 * g[k] for k in p}
    mlp.SGD(0.03).step(p, g)
    for k in p:
        np.testing.assert_allclose(p[k], expected[k], rtol=1e-15)


def test_momentum_matches_reference_for_three_steps():
    lr, beta = 0.1, 0.8
    p = _params("tanh", np.float64)
    ref = {k: v.copy() for k, v in p.items()}
    vel = {k: np.zeros_like(v) for k, v in p.items()}
    opt = mlp.Momentum(lr, beta)
    for step in range(3):
        g = _grads(10 + step)
        opt.step(p, g)
        for k in ref:  # v_t = beta v_{t-1} + g_t;  p_t = p_{t-1} - lr v_t
            vel[k] = beta * vel[k] + g[k]
            ref[k] = ref[k] - lr * vel[k]
    for k in p:
        np.testing.assert_allclose(p[k], ref[k], rtol=1e-13)


def test_adam_matches_reference_for_three_steps():
    lr, b1, b2, eps = 0.01, 0.9, 0.999, 1e-8
    p = _params("tanh", np.float64)
    ref = {k: v.copy() for k, v in p.items()}
    m = {k: np.zeros_like(v) for k, v in p.items()}
    v2 = {k: np.zeros_like(v) for k, v in p.items()}
    opt = mlp.Adam(lr, b1, b2, eps)
    for t in (1, 2, 3):
        g = _grads(20 + t)
        opt.step(p, g)
        for k in ref:
            m[k] = b1 * m[k] + (1 - b1) * g[k]
            v2[k] = b2 * v2[k] + (1 - b2) * g[k] ** 2
            m_hat = m[k] / (1 - b1 ** t)
            v_hat = v2[k] / (1 - b2 ** t)
            ref[k] = ref[k] - lr * m_hat / (np.sqrt(v_hat) + eps)
    for k in p:
        np.testing.assert_allclose(p[k], ref[k], rtol=1e-12)


def test_adam_first_step_moves_each_weight_by_lr():
    # closed form: at t = 1, m_hat = g and v_hat = g^2, so the step is lr g / (|g| + eps),
    # lr * sign(g) up to eps
    p = _params("tanh", np.float64)
    before = mlp.copy_params(p)
    g = _grads(30)
    mlp.Adam(0.01).step(p, g)
    for k in p:
        np.testing.assert_allclose(before[k] - p[k], 0.01 * g[k] / (np.abs(g[k]) + 1e-8),
                                   rtol=1e-12)


@pytest.mark.parametrize("opt_name", ["momentum", "adam"])
def test_optimizer_state_dict_resumes_identically(opt_name):
    p1 = _params("tanh", np.float64)
    o1 = mlp.make_optimizer(opt_name, 0.01)
    for s in range(2):
        o1.step(p1, _grads(40 + s))
    p2 = mlp.copy_params(p1)
    o2 = mlp.make_optimizer(opt_name, 0.01)
    o2.load_state_dict(o1.state_dict())
    for s in range(2, 4):
        o1.step(p1, _grads(40 + s))
        o2.step(p2, _grads(40 + s))
    for k in p1:
        np.testing.assert_array_equal(p1[k], p2[k])


@pytest.mark.parametrize("max_norm,expect_clipped", [(0.5, True), (1e6, False)],
                         ids=["clipped", "untouched"])
def test_clip_grad_norm_caps_the_global_norm(max_norm, expect_clipped):
    g = _grads(50)
    before = {k: v.copy() for k, v in g.items()}
    norm0 = np.sqrt(sum(np.sum(v ** 2) for v in before.values()))
    returned = mlp.clip_grad_norm(g, max_norm)
    norm1 = np.sqrt(sum(np.sum(v ** 2) for v in g.values()))
    assert returned == pytest.approx(norm0, rel=1e-12)
    if expect_clipped:
        assert norm1 == pytest.approx(max_norm, rel=1e-12)
        for k in g:  # same direction: every array scaled by the same factor
            np.testing.assert_allclose(g[k], before[k] * (max_norm / norm0), rtol=1e-12)
    else:
        for k in g:
            np.testing.assert_array_equal(g[k], before[k])


@pytest.mark.parametrize("opt_name", ["sgd", "momentum", "adam"])
@pytest.mark.parametrize("activation", mlp.ACTIVATIONS)
def test_float32_stays_float32(activation, opt_name):
    p = _params(activation, np.float32)
    x = np.random.default_rng(6).normal(size=(N, D))  # float64 input: cast, not promoted
    q, cache = mlp.forward(p, x, activation)
    assert q.dtype == np.float32
    grads = mlp.backward(p, cache, np.ones((N, A)))
    mlp.clip_grad_norm(grads, 0.1)
    mlp.make_optimizer(opt_name, 0.01).step(p, grads)
    mlp.sgd_update_single(p, x[0], 1, 0.5, 0.01, activation, "huber")
    for k in mlp.PARAM_KEYS:
        assert p[k].dtype == np.float32, k
        assert grads[k].dtype == np.float32, k


@pytest.mark.parametrize("activation", mlp.ACTIVATIONS)
def test_init_is_seeded_and_scaled(activation):
    a = mlp.init_params(64, 128, 6, activation, np.random.default_rng(7), np.float64)
    b = mlp.init_params(64, 128, 6, activation, np.random.default_rng(7), np.float64)
    for k in mlp.PARAM_KEYS:
        np.testing.assert_array_equal(a[k], b[k])
    # Glorot uniform var = 2/(fan_in+fan_out); He normal var = 2/fan_in
    want = 2 / 64 if activation == "relu" else 2 / (64 + 128)
    assert np.var(a["W1"]) == pytest.approx(want, rel=0.1)
    assert not a["b1"].any() and not a["b2"].any()
