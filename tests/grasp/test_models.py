from __future__ import annotations

import pytest
import torch

from cellbrain.grasp.models import ARCHITECTURES, THESIS_PARAMETERS, parameters


@pytest.mark.parametrize("arch", ["cnn", "transformer"])
def test_shapes_and_parameter_counts_match_the_thesis(arch):
    model = ARCHITECTURES[arch]()
    assert parameters(model) == THESIS_PARAMETERS[arch]
    out = model.eval()(torch.rand(7, 21, 3))
    assert out.shape == (7, 4)


def test_dropout_only_in_training():
    torch.manual_seed(0)
    model = ARCHITECTURES["cnn"]()
    x = torch.rand(3, 21, 3)
    model.eval()
    assert torch.equal(model(x), model(x))
    model.train()
    assert not torch.equal(model(x), model(x))
