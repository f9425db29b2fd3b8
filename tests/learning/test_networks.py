"""Network shapes, the paper network's parameter count, and exactness of the CPU speed-ups."""

from __future__ import annotations

import copy

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from navkit.learning.networks import (  # noqa: E402
    NETWORKS,
    ActorCritic,
    Backbone,
    LinearHeadCNN,
    MaxPool3,
    count_parameters,
    for_inference,
    fuse_batchnorm,
    network_spec,
)


def test_paper_network_has_2_63_million_parameters():
    model = ActorCritic("paper")
    n = count_parameters(model)
    assert n == 2_631_493
    assert round(n / 1e6, 2) == 2.63
    # the parts: backbone 2.40 M, FC 514 -> 256, actor 256 -> 256 -> 2 (+ log std),
    # critic 256 -> 128 -> 1
    assert count_parameters(model.features.backbone) == 2_400_320
    assert count_parameters(model.features.fc) == 514 * 256 + 256
    assert count_parameters(model.pi) + count_parameters(model.action) == 256 * 256 + 256 + 514
    assert count_parameters(model.vf) + count_parameters(model.value) == 256 * 128 + 128 + 129


def test_compact_is_the_same_topology_narrower():
    paper, compact = ActorCritic("paper"), ActorCritic("compact")
    kinds = [type(m).__name__ for m in paper.modules()]
    assert kinds == [type(m).__name__ for m in compact.modules()]
    assert count_parameters(compact) < count_parameters(paper) / 10
    assert network_spec("compact").stem_stride == 2


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n == "paper"
                                  else n for n in sorted(NETWORKS)])
def test_shapes(name):
    model = ActorCritic(name).eval()
    x = torch.zeros(3, 19202)
    with torch.no_grad():
        a, v = model.act_value(x)
        assert model(x).shape == (3, 2)
    assert a.shape == (3, 2) and v.shape == (3,)
    spec = network_spec(name)
    assert Backbone(spec)(torch.zeros(2, 3, 80, 80)).shape == (2, 2 * spec.widths[2])
    assert LinearHeadCNN(name)(x).shape == (3, 2)


@pytest.mark.slow
def test_paper_feature_maps_are_80_40_20():
    bb = Backbone(network_spec("paper")).eval()
    x = torch.zeros(1, 3, 80, 80)
    with torch.no_grad():
        s = bb.stem(x)
        x1 = bb.layer1(s)
        x2 = bb.extra2(bb.layer2(x1), x1)
        x3 = bb.extra3(bb.layer3(x2), s)
    assert s.shape == (1, 64, 80, 80) and x1.shape == (1, 128, 80, 80)
    assert x2.shape == (1, 256, 40, 40) and x3.shape == (1, 512, 20, 20)


def test_critic_free_model_has_no_value():
    with pytest.raises(RuntimeError, match="without a critic"):
        ActorCritic("compact", critic=False).act_value(torch.zeros(1, 19202))


@pytest.mark.parametrize("stride", [1, 2])
def test_maxpool3_equals_torch_maxpool(stride):
    x = torch.randn(2, 4, 11, 10)
    assert torch.equal(MaxPool3(stride)(x), torch.nn.MaxPool2d(3, stride, 1)(x))


def test_fused_batchnorm_same_outputs():
    torch.manual_seed(0)
    model = ActorCritic("compact")
    model.train()
    with torch.no_grad():  # give the batch norms non-trivial statistics
        for _ in range(3):
            model(torch.randn(8, 19202))
    model.eval()
    fused = fuse_batchnorm(copy.deepcopy(model))
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in fused.modules())
    x = torch.randn(4, 19202)
    with torch.no_grad():
        assert torch.allclose(model(x), fused(x), atol=1e-5)
    with pytest.raises(ValueError, match="eval mode"):
        fuse_batchnorm(ActorCritic("compact").train())


def test_unknown_network():
    with pytest.raises(ValueError, match="unknown network 'huge'"):
        ActorCritic("huge")


def test_for_inference_in_bfloat16_is_close_to_float32():
    torch.manual_seed(0)
    model = ActorCritic("compact").eval()
    x = torch.rand(1, 19202) * 2 - 1
    with torch.no_grad():
        full = model(x)
        assert for_inference(model, "float32") is model
        half = for_inference(copy.deepcopy(model), "bfloat16", force=True)(x)
    assert half.dtype == torch.float32 and half.shape == full.shape
    assert full.abs().min() > 0.01  # outputs of this seed are not ~0, so the bound means something
    assert torch.allclose(half, full, atol=2e-3)
    with pytest.raises(ValueError, match="unknown precision"):
        for_inference(model, "float16")
    with pytest.raises(ValueError, match="eval mode"):
        for_inference(ActorCritic("compact").train(), "bfloat16")


def test_nearness_spreads_the_last_metres_and_is_zero_beyond():
    from navkit.learning.networks import Nearness

    ranges = torch.tensor([0.3, 0.5, 1.5, 3.0, 10.0, 30.0])
    rows = (ranges / 15.0 - 1.0).reshape(1, 1, -1)  # the features' scaling
    out = Nearness(3.0)(rows)
    assert out.shape == (1, 2, 6) and torch.equal(out[:, :1], rows)
    assert torch.allclose(out[0, 1], torch.tensor([0.9, 5 / 6, 0.5, 0.0, 0.0, 0.0]), atol=1e-5)
    # 0.3 m and 0.5 m differ (about) 5x more in nearness than in the scaled range
    assert float(out[0, 1, 0] - out[0, 1, 1]) > 4.9 * float(rows[0, 0, 1] - rows[0, 0, 0])
    net = ActorCritic("cpu-near")
    assert net.features.backbone.lidar[1].in_channels == 40  # 20 rows and their nearness


def test_the_set_encoder_reads_each_pedestrian_at_its_cell_nearest_first():
    from navkit.learning.features import FLAT_SIZE, pedestrian_grids
    from navkit.learning.networks import SetEncoder, network_spec

    enc = SetEncoder(network_spec("cpu-set"))
    pos = np.array([[3.1, -2.2], [0.6, 0.3], [12.0, 8.0]])
    vel = np.array([[0.5, 0.1], [-0.4, 0.2], [0.3, 0.3]])
    grids = torch.from_numpy(pedestrian_grids(pos, vel))[None]
    pts, mask = enc.pedestrian_points(grids)
    assert mask[0].tolist() == [True] * 3 + [False] * (enc.points - 3)
    order = [1, 0, 2]  # nearest first
    xy = pts[0, :3, :2].numpy() * 10.0
    assert np.all(np.abs(xy - pos[order]) <= 0.125 + 1e-6)  # within half a 0.25 m cell
    assert np.allclose(pts[0, :3, 2:4].numpy(), vel[order] / 2.0, atol=1e-6)  # grid units
    assert float(pts[0, 3:].abs().sum()) == 0.0
    # the features do not depend on the order of the pedestrians, and an empty grid works
    net = ActorCritic("cpu-set")
    obs = torch.zeros(2, FLAT_SIZE)
    obs[0, 6400:] = torch.cat([grids.flatten(), torch.zeros(2)])
    perm = pedestrian_grids(pos[::-1], vel[::-1])
    obs[1, 6400:] = torch.cat([torch.from_numpy(perm).flatten(), torch.zeros(2)])
    out = net(obs)
    assert torch.allclose(out[0], out[1])
    assert torch.isfinite(net(torch.zeros(1, obs.shape[1]))).all()


@pytest.mark.parametrize("occupied", [0, 1, 23, 24, 25, 60])
def test_the_set_encoders_decision_path_gives_the_batched_paths_points(occupied):
    """At batch 1 without gradients (a planner's decision) the points come from numpy; they
    must be the batched path's, bit for bit, ties in distance included."""
    from navkit.learning.networks import SetEncoder, network_spec

    enc = SetEncoder(network_spec("cpu-set"))
    rng = np.random.default_rng(occupied)
    grids = torch.zeros(1, 2, 80, 80)
    cells = rng.choice(80 * 40, occupied // 2, replace=False)
    rows, cols = cells // 40, cells % 40
    for r, c in zip(rows, cols, strict=True):  # each with its mirror: equal distances
        grids[0, :, r, c] = torch.from_numpy(rng.standard_normal(2).astype(np.float32))
        grids[0, :, r, 79 - c] = torch.from_numpy(rng.standard_normal(2).astype(np.float32))
    if occupied % 2:
        grids[0, 0, 5, 40] = 0.7  # one velocity component alone makes a cell occupied
    batched = enc.pedestrian_points(grids.expand(2, -1, -1, -1))
    with torch.no_grad():
        single = enc.pedestrian_points(grids)
    assert torch.equal(single[1], batched[1][:1])
    assert torch.equal(single[0], batched[0][:1])
    assert int(single[1].sum()) == min(occupied, enc.points)


def test_a_traced_set_encoder_still_reads_the_pedestrians():
    """Tracing (the bfloat16 inference path) runs the batched points, not the numpy ones,
    which a trace would keep as constants."""
    import warnings

    from navkit.learning.features import FLAT_SIZE

    net = ActorCritic("cpu-set").eval()
    a, b = torch.zeros(1, FLAT_SIZE), torch.zeros(1, FLAT_SIZE)
    b[0, 6400 + 3 * 80 + 40] = 0.8  # one pedestrian's vx, near the robot
    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        traced = torch.jit.trace(net, a)
        assert not torch.allclose(net(a), net(b))
        assert torch.allclose(traced(b), net(b), atol=1e-6)


def test_the_planners_accept_every_network_variant():
    from typing import get_args

    from navkit.learning.policies import LearnedParams

    allowed = get_args(get_args(LearnedParams.model_fields["network"].annotation)[0])
    assert set(allowed) == set(NETWORKS)


def test_the_set_input_of_stored_samples_gives_the_flat_observations_features():
    """The PPO update feeds the ``cpu-set`` network its parts (rollouts.rollout_batches with
    ``points``) instead of the flat observations: the same actions and values, bit for bit,
    for samples with no pedestrian, a few, more than the encoder reads, and equal distances."""
    from navkit.learning.demos import DemoBuffer
    from navkit.learning.features import DRLVOFeatures
    from navkit.learning.networks import set_input
    from navkit.learning.rollouts import rollout_batches

    rng = np.random.default_rng(3)
    buf = DemoBuffer()
    for occupied in (0, 3, 24, 40, 7):
        peds = np.zeros((2, 80, 80), np.float32)
        for cell in rng.choice(80 * 40, occupied // 2 + 1, replace=False)[:occupied // 2]:
            r, c = divmod(int(cell), 40)
            peds[:, r, c] = rng.uniform(-1, 1, 2)
            peds[:, r, 79 - c] = rng.uniform(-1, 1, 2)  # its mirror: the same distance
        if occupied % 2:
            peds[1, 2, 41] = -0.4  # one velocity component alone
        lidar = rng.uniform(-1, 1, (20, 80)).astype(np.float16).astype(np.float32)
        buf.add(DRLVOFeatures(lidar, peds, rng.uniform(-1, 1, 2).astype(np.float32)),
                np.zeros(2, np.float32))
    net = ActorCritic("cpu-set", critic=True)
    decided = DRLVOFeatures(lidar, peds, np.array([0.3, -0.8]))  # a rollout's decision
    with torch.no_grad():
        assert torch.equal(net(set_input(decided.lidar, decided.peds, decided.goal,
                                         net.spec.set_points)),
                           net(torch.from_numpy(decided.flat()[None])))
    flat, _ = rollout_batches("drlvo", [buf.arrays()])
    parts, _ = rollout_batches("drlvo", [buf.arrays()], net.spec.set_points)
    idx = np.array([4, 0, 2, 1, 3, 2])
    with torch.no_grad():
        a_flat, v_flat = net.act_value(flat(idx))
        a_parts, v_parts = net.act_value(parts(idx))
    assert torch.equal(a_flat, a_parts) and torch.equal(v_flat, v_parts)
    assert parts(idx).mask.sum(1).tolist() == [7, 0, 24, 3, 24, 24]


@pytest.mark.parametrize("network", ["cpu-set", "cpu"])
def test_the_decision_function_gives_the_modules_actions(network):
    """Planners and rollouts decide through decision_function (a frozen trace on the set
    encoder's parts): the eager module's output, bit for bit."""
    from navkit.learning.features import DRLVOFeatures, pedestrian_grids
    from navkit.learning.networks import decision_function

    torch.manual_seed(0)
    net = ActorCritic(network).eval()
    decide = decision_function(net)
    rng = np.random.default_rng(1)
    for n_peds in (0, 2, 30):
        peds = pedestrian_grids(rng.uniform([0, -9], [19, 9], (n_peds, 2)),
                                rng.uniform(-1.5, 1.5, (n_peds, 2)))
        f = DRLVOFeatures(rng.uniform(-1, 1, (20, 80)).astype(np.float32), peds,
                          rng.uniform(-1, 1, 2).astype(np.float32))
        with torch.no_grad():
            assert torch.equal(decide(f), net(torch.from_numpy(f.flat())[None]))
