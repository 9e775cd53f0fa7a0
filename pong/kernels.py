"""Faster CPU forms of two layers of the PPO networks, the same functions computed another way.

On one CPU thread two pieces of the 128x128 actor and critic cost far more than their arithmetic:
- ``torch.tanh`` takes 2.3x as long as ``torch.sigmoid`` on a 1,024 x 128 batch, as long as the
  128x128 matrix product before it. ``SigmoidTanh`` computes tanh(x) = 2 sigmoid(2x) - 1
  (within 2e-7 of ``torch.tanh``) and its gradient from the output, as ``torch.tanh`` does.
- The weight gradient of the 6-input first layer, g^T x (128 x 1,024 by 1,024 x 6), takes
  several times as long as the same product taken as (x^T g)^T. ``NarrowInputLinear`` is
  ``nn.Linear`` with that order in its backward pass.

``squatsim bench pong`` measures both against ``torch.tanh`` and ``nn.Linear``
(docs/pong.md, "Speed").
"""

from __future__ import annotations

import torch
from torch import nn


def _sigmoid_tanh(x: torch.Tensor) -> torch.Tensor:
    return torch.sigmoid(x * 2).mul_(2).sub_(1)


class _SigmoidTanh(torch.autograd.Function):
    @staticmethod
    def forward(ctx, x: torch.Tensor) -> torch.Tensor:
        y = _sigmoid_tanh(x)
        ctx.save_for_backward(y)
        return y

    @staticmethod
    def backward(ctx, grad: torch.Tensor) -> torch.Tensor:
        (y,) = ctx.saved_tensors
        return torch.ops.aten.tanh_backward(grad, y)  # grad * (1 - y^2), one pass


class SigmoidTanh(nn.Module):
    """tanh as 2 sigmoid(2x) - 1: an ``activation_fn`` for SB3 in place of ``nn.Tanh``."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not torch.is_grad_enabled():  # acting: the same values without autograd's overhead
            return _sigmoid_tanh(x)
        return _SigmoidTanh.apply(x)


class _NarrowInputLinear(torch.autograd.Function):
    @staticmethod
    def forward(ctx, x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
        ctx.save_for_backward(x, weight)
        return torch.addmm(bias, x, weight.t())

    @staticmethod
    def backward(ctx, grad: torch.Tensor):
        x, weight = ctx.saved_tensors
        grad_x = grad.mm(weight) if ctx.needs_input_grad[0] else None
        grad_weight = x.t().mm(grad).t()  # (x^T g)^T: the fast order for few inputs
        return grad_x, grad_weight, grad.sum(0)


class NarrowInputLinear(nn.Linear):
    """``nn.Linear`` (same parameters and initialisation) whose weight gradient is taken as
    (x^T g)^T, fast when the layer has few inputs; for 2-D input with a bias."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.dim() != 2 or self.bias is None:
            return super().forward(x)
        if not torch.is_grad_enabled():  # acting: the same product without autograd's overhead
            return torch.addmm(self.bias, x, self.weight.t())
        return _NarrowInputLinear.apply(x, self.weight, self.bias)


def narrow_first_layers(module: nn.Module) -> int:
    """Turn every ``nn.Linear`` of ``module`` with at most 16 inputs into a NarrowInputLinear in
    place (its parameters untouched); returns how many it turned."""
    turned = 0
    for layer in module.modules():
        if type(layer) is nn.Linear and layer.in_features <= 16:
            layer.__class__ = NarrowInputLinear
            turned += 1
    return turned
