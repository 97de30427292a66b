"""RBFPolicy.save / load: tensors + JSON metadata, read back with weights_only=True."""

import json

import numpy as np
import pytest
import torch

from robogp.models.mcpilco import RBFPolicy, read_policy_metadata


def test_a_saved_policy_loads_back_with_the_same_forces(tmp_path):
    policy = RBFPolicy(units=12, force_limit=7.5, seed=5)
    with torch.no_grad():
        policy.weights.mul_(10.0)
    meta_path = policy.save(tmp_path / "policy.pt", {"source": {"seed": 5}})
    assert meta_path == tmp_path / "policy.json"
    meta = json.loads(meta_path.read_text())
    assert meta["units"] == 12 and meta["force_limit"] == 7.5 and meta["source"] == {"seed": 5}
    torch.load(tmp_path / "policy.pt", weights_only=True)                  # tensors only
    loaded = RBFPolicy.load(tmp_path / "policy.pt")
    states = torch.as_tensor(np.random.default_rng(0).normal(0, 1.5, (50, 4)))
    with torch.no_grad():
        expected, got = policy(states), loaded(states)
    assert expected.abs().max() > 1.0                                      # forces, not zeros
    torch.testing.assert_close(got, expected, rtol=0, atol=0)
    assert loaded.force([0.1, 3.0, 0.0, -0.2]) == policy.force([0.1, 3.0, 0.0, -0.2])


def test_a_missing_or_foreign_file_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="RBFPolicy.save"):
        RBFPolicy.load(tmp_path / "none.pt")
    RBFPolicy(units=3).save(tmp_path / "p.pt")
    (tmp_path / "p.json").write_text(json.dumps({"format": 99}))
    with pytest.raises(ValueError, match="policy format"):
        read_policy_metadata(tmp_path / "p.pt")
