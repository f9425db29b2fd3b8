"""bfloat16 only where the CPU runs it natively; float32 with one warning elsewhere (issue 16)."""

from __future__ import annotations

import copy
import warnings

import pytest
import torch

from navkit.learning import networks
from navkit.learning.networks import ActorCritic, cpu_capability, for_inference


@pytest.fixture
def model():
    torch.manual_seed(0)
    return ActorCritic("compact").eval()


def test_without_native_bfloat16_float32_is_used_after_one_warning(model, monkeypatch):
    monkeypatch.setattr(networks, "cpu_runs_bfloat16", lambda: False)
    monkeypatch.setattr(networks, "_WARNED", [])
    with pytest.warns(RuntimeWarning, match=r"precision=bfloat16 needs native bfloat16 "
                                            r"\(AVX512-BF16 or AMX\).*using float32"):
        assert for_inference(model, "bfloat16") is model
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert for_inference(model, "bfloat16") is model  # one warning per process


def test_native_or_forced_bfloat16_runs_bfloat16(model, monkeypatch):
    x = torch.rand(1, 19202) * 2 - 1
    monkeypatch.setattr(networks, "cpu_runs_bfloat16", lambda: True)
    run = for_inference(copy.deepcopy(model), "bfloat16")
    assert run is not model and run(x).dtype == torch.float32
    monkeypatch.setattr(networks, "cpu_runs_bfloat16", lambda: False)
    forced = for_inference(copy.deepcopy(model), "bfloat16", force=True)
    assert forced is not model


def test_cpu_capability_names_the_vector_level_and_bfloat16():
    text = cpu_capability()
    assert text.startswith(str(torch.backends.cpu.get_cpu_capability()))
    assert ("no native bfloat16" in text) != networks.cpu_runs_bfloat16()
