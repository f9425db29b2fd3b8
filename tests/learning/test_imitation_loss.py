"""The brake-weighted imitation loss (navkit.learning.imitation.weighted_mse)."""
import numpy as np
import pytest

torch = pytest.importorskip("torch")

from navkit.learning.imitation import STOP_LABEL, label_weights, weighted_mse  # noqa: E402


def test_weight_one_is_the_plain_mse():
    rng = np.random.default_rng(0)
    pred = torch.from_numpy(rng.uniform(-1, 1, (64, 2)))
    labels = torch.from_numpy(rng.uniform(-1, 1, (64, 2)))
    plain = ((pred - labels) ** 2).mean()
    assert torch.allclose(weighted_mse(pred, labels, 1.0), plain)


def test_only_stop_labels_are_weighted():
    labels = torch.tensor([[-1.0, 0.3], [STOP_LABEL - 1e-3, -0.5], [STOP_LABEL, 0.0],
                           [1.0, 1.0]])
    assert label_weights(labels, 3.0).tolist() == [3.0, 3.0, 1.0, 1.0]


def test_the_fit_of_an_ambiguous_state_leans_to_stopping():
    """One state, labelled 'stop' (-1) as often as 'full speed' (+1): the plain MSE fits the
    average 0; with stop weight 3 the minimiser is (3 * -1 + 1) / 4 = -0.5."""
    labels = torch.tensor([[-1.0, 0.0], [1.0, 0.0]] * 8)
    for weight, expected in ((1.0, 0.0), (3.0, -0.5)):
        mean = torch.zeros(2, requires_grad=True)
        opt = torch.optim.SGD([mean], lr=0.2)
        for _ in range(300):
            loss = weighted_mse(mean.expand(len(labels), 2), labels, weight)
            opt.zero_grad()
            loss.backward()
            opt.step()
        assert mean[0].item() == pytest.approx(expected, abs=1e-4)
        assert mean[1].item() == pytest.approx(0.0, abs=1e-6)
