"""The torch nets' deployable form: raw frames in, P(release) out (``model.ts``, ``model.pt2``
and the source of ``model.onnx``). Its own module so that loading the other formats never
imports torch."""

from __future__ import annotations

from typing import Any

import torch
from torch import Tensor, nn

from gripnet.rules.window import window_span


class ReleaseNet(nn.Module):
    """``[N, span, rows, cols]`` raw frames (oldest first) -> P(release) ``[N]``.

    The net keeps its own mask (masked cells never reach it) and BatchNorm statistics; this
    wrapper adds the window's stride and the sigmoid.
    """

    def __init__(self, net: nn.Module, stride: int) -> None:
        super().__init__()
        self.net = net.eval()
        shape: Any = net  # gripnet's nets carry k and in_shape as plain attributes
        self.k = int(shape.k)
        self.stride = int(stride)
        self.span = window_span(self.k, self.stride)
        self.rows = int(shape.in_shape[0])
        self.cols = int(shape.in_shape[1])

    def forward(self, frames: Tensor) -> Tensor:
        if frames.dim() != 4 or frames.shape[1] != self.span:
            raise ValueError("expected frames [N, span, rows, cols] with the model's span")
        if frames.shape[2] != self.rows or frames.shape[3] != self.cols:
            raise ValueError("the frame shape does not match the model's layout")
        x = frames[:, 0 :: self.stride].to(torch.float32)
        return torch.sigmoid(self.net(x))
