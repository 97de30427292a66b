"""The inverse-dynamics bench's protocol pieces: training subsets and the efficiency headline."""

import numpy as np
import pytest

from robogp.diagrams.benches.inverse_dynamics import _efficiency_headline, training_rows


def test_stride_rows_spread_over_the_whole_record_and_prefix_rows_take_its_start():
    stride = training_rows(250, 4000, "stride")
    assert stride.size == np.unique(stride).size == 250
    assert stride[0] == 0 and stride[-1] == 3999
    assert np.ptp(np.diff(stride)) <= 1
    np.testing.assert_array_equal(training_rows(250, 4000, "prefix"), np.arange(250))


def test_an_unknown_subset_is_refused_by_name():
    with pytest.raises(ValueError, match="stride"):
        training_rows(10, 100, "random")


def test_the_efficiency_headline_counts_sizes_and_ratios():
    curves = {"GIP": [4.0, 1.0], "PP": [1.0, 1.0], "RBF": [3.0, 2.0], "NN": [5.0, 3.0]}
    head = _efficiency_headline("efficiency", {"sizes": [10, 20], "gmse": curves})
    assert head["efficiency_gip_below_rbf_nn_sizes"] == 1
    assert head["efficiency_gip_over_pp_max"] == 4.0
    assert head["efficiency_gip_over_pp_largest"] == 1.0
    assert head["efficiency_nn_gmse_n20"] == 3.0
