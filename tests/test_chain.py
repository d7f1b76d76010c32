import numpy as np
import pytest

from kinexplore.identification import STRUCTURES, DualArmRobot, PlanarArm, chain_model
from kinexplore.identification.se2 import compose, inverse, relative, wrap_angle

EXPECTED_CONSTANTS = {"": 3, "R": 4, "P": 3, "RR": 5, "RP": 4, "PR": 4, "PP": 1}


@pytest.mark.parametrize("structure", STRUCTURES)
def test_jacobians_match_finite_differences(structure, rng):
    model = chain_model(structure)
    for _ in range(5):
        x = rng.normal(size=model.n_params)
        q = rng.normal(size=(7, model.p))
        a, b = model.jacobians(x, q)
        eps = 1e-6
        for k in range(model.n_params):
            e = np.zeros(model.n_params)
            e[k] = eps
            numeric = (model.predict(x + e, q) - model.predict(x - e, q)) / (2 * eps)
            np.testing.assert_allclose(a[:, :, k], numeric, atol=1e-8)
        for j in range(model.p):
            e = np.zeros((1, model.p))
            e[0, j] = eps
            numeric = (model.predict(x, q + e) - model.predict(x, q - e)) / (2 * eps)
            np.testing.assert_allclose(b[:, :, j], numeric, atol=1e-8)


@pytest.mark.parametrize("structure", STRUCTURES)
def test_constant_count_and_full_rank(structure, rng):
    """The minimal forms: every constant is excited by generic motion (full-rank information)."""
    from kinexplore.identification.block_solver import reduced_information

    model = chain_model(structure)
    assert model.n_params == EXPECTED_CONSTANTS[structure]
    x = model.canonical(rng.uniform(0.1, 0.4, model.n_params))[0]
    q = rng.uniform(-1, 1, (50, model.p))
    _, a, b = model.evaluate_planes(x, np.ascontiguousarray(q.T))
    info = reduced_information(a, b)
    assert np.linalg.matrix_rank(info) == model.n_params


@pytest.mark.parametrize("structure", STRUCTURES)
def test_canonical_form_is_same_chain(structure, rng):
    model = chain_model(structure)
    x = rng.normal(size=model.n_params) * 2
    q = rng.normal(size=(6, model.p))
    xc, qc = model.canonical(x, q)
    z, zc = model.predict(x, q), model.predict(xc, qc)
    np.testing.assert_allclose(z[:, :2], zc[:, :2], atol=1e-12)
    np.testing.assert_allclose(wrap_angle(z[:, 2] - zc[:, 2]), 0, atol=1e-12)
    lengths = np.array([n.startswith("a") for n in model.param_names])
    assert np.all(xc[lengths] >= 0)
    assert np.all(np.abs(xc[model.angle_params]) <= np.pi)
    for name in (n for n in model.param_names if n.startswith("a")):
        xf, qf = model.flip(xc, qc, name)
        assert not np.allclose(xf, xc)
        zf = model.predict(xf, qf)
        np.testing.assert_allclose(zf[:, :2], zc[:, :2], atol=1e-12)
        np.testing.assert_allclose(wrap_angle(zf[:, 2] - zc[:, 2]), 0, atol=1e-12)
        np.testing.assert_allclose(model.parameter_errors(xf, xc), 0, atol=1e-12)


def test_scissors_closure_matches_paper():
    """Example 1's closure equations (paper section 4.1)."""
    model = chain_model("R")
    a0, a1, t0, t2 = 0.25, 0.25, 0.0, np.pi
    t1 = np.array([[-2.38]])
    z = model.predict([a0, a1, t0, t2], t1)[0]
    assert z[0] == pytest.approx(a0 * np.cos(t0) + a1 * np.cos(t0 + t1[0, 0]))
    assert z[1] == pytest.approx(a0 * np.sin(t0) + a1 * np.sin(t0 + t1[0, 0]))
    assert z[2] == pytest.approx(t0 + t1[0, 0] + t2)


def test_wrap_angle_interval():
    a = wrap_angle(np.array([np.pi, -np.pi, 3 * np.pi, 0.1, -7.0]))
    assert np.all(a > -np.pi) and np.all(a <= np.pi)
    assert a[0] == pytest.approx(np.pi) and a[1] == pytest.approx(np.pi)


def test_se2_inverse_and_relative(rng):
    a, b = rng.normal(size=3), rng.normal(size=3)
    np.testing.assert_allclose(compose(a, inverse(a))[:2], 0, atol=1e-12)
    np.testing.assert_allclose(compose(a, relative(a, b))[:2], b[:2], atol=1e-12)


def test_arm_forward_jacobian_and_inverse(rng):
    arm = PlanarArm((0.3, -0.2, 0.4), (0.8, 0.6))
    q = np.array([0.3, 1.1])
    jac = arm.jacobian(q)
    eps = 1e-6
    for j in range(2):
        e = np.zeros(2)
        e[j] = eps
        np.testing.assert_allclose(jac[:, j], (arm.forward(q + e) - arm.forward(q - e)) / (2 * eps),
                                   atol=1e-8)
    for elbow in (1, -1):
        sol = arm.inverse(arm.forward(q)[:2], elbow=elbow)
        np.testing.assert_allclose(arm.forward(sol)[:2], arm.forward(q)[:2], atol=1e-12)
    with pytest.raises(ValueError, match="out of reach"):
        arm.inverse([10.0, 0.0])
    with pytest.raises(ValueError):
        PlanarArm((0, 0, 0), (1.0, -1.0))


def test_relative_pose_is_eq5():
    robot = DualArmRobot()
    q = np.array([0.4, 0.9, 2.5, -0.8])
    t1, t2 = robot.end_effectors(q)
    z = robot.relative_pose(q)
    np.testing.assert_allclose(compose(t1, z)[:2], t2[:2], atol=1e-12)
    assert wrap_angle(t1[2] + z[2] - t2[2]) == pytest.approx(0.0, abs=1e-12)
