"""pong.kernels: the faster tanh and first-layer backward compute the same functions."""

import numpy as np
import pytest
import torch
from torch import nn

from pong.agents import PPOSettings, make_ppo
from pong.kernels import NarrowInputLinear, SigmoidTanh, narrow_first_layers
from pong.vec_env import make_vec_env


def test_sigmoid_tanh_is_tanh_in_value_and_gradient():
    x = torch.linspace(-12, 12, 4001)
    assert torch.allclose(SigmoidTanh()(x), torch.tanh(x), atol=3e-7, rtol=0)
    xd = torch.randn(64, 5, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(SigmoidTanh(), (xd,))
    a = x.clone().requires_grad_(True)
    b = x.clone().requires_grad_(True)
    SigmoidTanh()(a).sum().backward()
    torch.tanh(b).sum().backward()
    assert torch.allclose(a.grad, b.grad, atol=1e-6, rtol=0)


def test_narrow_input_linear_is_linear_in_value_and_gradients():
    torch.manual_seed(0)
    plain = nn.Linear(7, 32).double()
    narrow = nn.Linear(7, 32).double()
    narrow.load_state_dict(plain.state_dict())
    assert narrow_first_layers(nn.Sequential(narrow, nn.Linear(32, 3))) == 1  # wide layer kept
    assert type(narrow) is NarrowInputLinear
    x = torch.randn(300, 7, dtype=torch.float64, requires_grad=True)
    grads = []
    for layer in (plain, narrow):
        layer.zero_grad()
        x.grad = None
        out = layer(x)
        (out * torch.arange(32.0, dtype=torch.float64)).sum().backward()
        grads.append((out.detach(), x.grad.clone(), layer.weight.grad.clone(),
                      layer.bias.grad.clone()))
    for p, n in zip(*grads):
        assert torch.allclose(p, n, atol=1e-10)
    assert torch.autograd.gradcheck(narrow, (x[:20].detach().requires_grad_(True),))


def test_fast_kernels_keep_the_initial_network_and_its_outputs():
    models = {k: make_ppo(make_vec_env(4, seed=1), PPOSettings(n_envs=4, kernels=k), seed=5)
              for k in ("torch", "fast")}
    fast, plain = models["fast"].policy, models["torch"].policy
    assert {type(m) for m in fast.modules()} >= {SigmoidTanh, NarrowInputLinear}
    assert nn.Tanh not in {type(m) for m in fast.modules()}
    for (name, p), q in zip(plain.state_dict().items(), fast.state_dict().values()):
        assert torch.equal(p, q), name  # same initialisation, parameter for parameter
    obs = torch.as_tensor(np.random.default_rng(0).random((256, 6)), dtype=torch.float32)
    with torch.no_grad():
        for a, b in zip(plain.evaluate_actions(obs, torch.zeros(256)),
                        fast.evaluate_actions(obs, torch.zeros(256))):
            assert torch.allclose(a, b, atol=1e-5)


def test_kernels_setting_is_validated_and_old_records_read_as_torch():
    assert PPOSettings().kernels == "fast"
    assert PPOSettings.from_dict({}).kernels == "torch"
    assert PPOSettings.from_dict(PPOSettings().to_dict()) == PPOSettings()
    with pytest.raises(ValueError, match="kernels 'cuda' is not one of"):
        PPOSettings(kernels="cuda")


def test_acting_without_gradients_gives_the_training_forward_bit_for_bit():
    """The no-grad path (rollouts, tests) skips autograd but computes the same numbers, so a
    run's actions do not depend on whether gradients are recorded."""
    torch.manual_seed(1)
    x = torch.randn(50, 6)
    layer = nn.Linear(6, 128)
    narrow_first_layers(nn.Sequential(layer))
    for module, inp in ((layer, x), (SigmoidTanh(), torch.randn(50, 128) * 4)):
        with torch.no_grad():
            acting = module(inp)
        training = module(inp.clone().requires_grad_(True)).detach()
        assert torch.equal(acting, training)
