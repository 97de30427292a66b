"""Inverse-dynamics estimators: GIP against RBF on SCARA data, the shared fit/predict
interface of every estimator, and bad input."""

import numpy as np
import pytest
import torch

from robogp.diagrams.datasets import generate_dataset
from robogp.models.dynamics import (FEInverseDynamics, GIPInverseDynamics, NNInverseDynamics,
                                    PPInverseDynamics, RBFInverseDynamics, RigidBodyRegressor,
                                    SPInverseDynamics, nmse)
from robogp.models.robots import scara_urdf_text

SCARA_TYPES = ("revolute", "revolute", "prismatic", "revolute")


pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def scara():
    """Noiseless nominal SCARA: 200 training samples spread over 16 s, 300 test samples
    of another trajectory."""
    train, test = generate_dataset("scara", 16.0, 1), generate_dataset("scara", 3.0, 2)
    rows = slice(0, 1600, 8)
    return [a[rows] for a in (train.q, train.qd, train.qdd, train.tau)], \
        [test.q, test.qd, test.qdd, test.tau]


def test_gip_generalises_better_than_rbf_on_a_small_scara_dataset(scara):
    (q, qd, qdd, tau), (q_test, qd_test, qdd_test, tau_test) = scara
    errors = {}
    for name, estimator in (("gip", GIPInverseDynamics(SCARA_TYPES, max_iter=60)),
                            ("rbf", RBFInverseDynamics(4, max_iter=60))):
        estimator.fit(q, qd, qdd, tau)
        errors[name] = nmse(tau_test, estimator.predict(q_test, qd_test, qdd_test))
    assert (errors["gip"] < errors["rbf"]).sum() >= 3
    assert errors["gip"].mean() < errors["rbf"].mean()


def _estimators():
    regressor = RigidBodyRegressor(scara_urdf_text())
    fast = dict(max_iter=3)
    return {
        "gip": GIPInverseDynamics(SCARA_TYPES, **fast),
        "rbf": RBFInverseDynamics(4, **fast),
        "pp": PPInverseDynamics(regressor, **fast),
        "sp": SPInverseDynamics(regressor, **fast),
        "fe": FEInverseDynamics(regressor),
        "nn": NNInverseDynamics(4, hidden=16, epochs=2),
    }


@pytest.fixture(scope="module")
def fitted(scara):
    (q, qd, qdd, tau), _ = scara
    return {name: estimator.fit(q[:40], qd[:40], qdd[:40], tau[:40])
            for name, estimator in _estimators().items()}


@pytest.mark.parametrize("name", list(_estimators()))
def test_every_estimator_answers_in_the_shape_and_kind_of_its_input(fitted, scara, name):
    estimator = fitted[name]
    (q, qd, qdd, _), _ = scara
    tau_hat = estimator.predict(q[:7], qd[:7], qdd[:7])
    assert isinstance(tau_hat, np.ndarray) and tau_hat.shape == (7, 4) and np.isfinite(tau_hat).all()
    as_torch = estimator.predict(*(torch.as_tensor(a[:7]) for a in (q, qd, qdd)))
    assert torch.is_tensor(as_torch) and np.allclose(as_torch.numpy(), tau_hat)
    one = estimator.predict_torque(np.concatenate([q[3], qd[3]]), qdd[3])
    assert one.shape == (4,) and np.allclose(one, tau_hat[3])


@pytest.mark.parametrize("name", list(_estimators()))
def test_every_estimator_refuses_wrong_joint_counts_nan_and_predicting_unfitted(fitted, scara, name):
    (q, qd, qdd, tau), _ = scara
    with pytest.raises(ValueError, match="not fitted"):
        _estimators()[name].predict(q[:5], qd[:5], qdd[:5])
    with pytest.raises(ValueError, match=r"qd: expected shape \(N, 4\)"):
        fitted[name].predict(q[:5], qd[:5, :3], qdd[:5])
    bad = q[:5].copy()
    bad[2, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        fitted[name].predict(bad, qd[:5], qdd[:5])
    with pytest.raises(ValueError, match="tau"):
        _estimators()[name].fit(q[:20], qd[:20], qdd[:20], tau[:19])
    with pytest.raises(ValueError, match="predict_torque"):
        fitted[name].predict_torque(np.zeros(6), np.zeros(4))
