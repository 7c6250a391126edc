"""MiniRocket (Dempster, Schmidt and Webb, KDD 2021) for short multichannel pressure series.

A NumPy implementation of the multivariate MiniRocket transform, written here rather than
taken from aeon because aeon's numba pin (numba < 0.64) cannot run with the NumPy this
project uses (numba 0.63 needs NumPy < 2.4): installing aeon would downgrade NumPy under
torch and scikit-learn. The algorithm is the reference one:

* 84 fixed kernels of length 9 whose weights are -1 except three 2s (every choice of 3 of
  9 positions), so a kernel's response is ``3 * (x_a + x_b + x_c) - sum of all nine``;
* dilations ``floor(2 ** linspace(0, log2((L - 1) / 8), D))`` (unique), features spread
  over them as in the reference (``max_dilations_per_kernel``);
* each (kernel, dilation) combination reads a random subset of 1 .. min(C, 9) channels
  (their sum: the kernel is linear, so summing the channels' responses equals convolving
  the channels' sum);
* biases are quantiles (a low-discrepancy sequence) of the response to one random training
  window per combination;
* the feature is the proportion of positive values (PPV) of ``response - bias``, over the
  full zero-padded response for every other combination and over the unpadded part for
  the rest.

Series shorter than 9 points have no MiniRocket transform: windows need ``k >= 9`` frames.
Everything is vectorised over the windows and loops over the 84 * D combinations; a row's
features do not depend on its batch (element-wise float64 arithmetic).
"""

from __future__ import annotations

from itertools import combinations
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.utils.validation import check_is_fitted, check_random_state, validate_data

KERNEL_LENGTH = 9
KERNEL_INDICES = np.array(list(combinations(range(KERNEL_LENGTH), 3)), dtype=np.int64)
N_KERNELS = len(KERNEL_INDICES)  # 84

# Windows transformed at once: bounds the [rows, L, features-per-kernel] comparison array.
_CHUNK = 2048


def fit_dilations(
    length: int, n_features: int, max_dilations_per_kernel: int
) -> tuple[np.ndarray, np.ndarray]:
    """``(dilations, features per dilation)`` of the reference MiniRocket for a series length."""
    per_kernel = n_features // N_KERNELS
    true_max = min(per_kernel, max_dilations_per_kernel)
    multiplier = per_kernel / true_max
    max_exponent = np.log2((length - 1) / (KERNEL_LENGTH - 1))
    dilations, counts = np.unique(
        np.logspace(0, max_exponent, true_max, base=2).astype(np.int64), return_counts=True
    )
    counts = (counts * multiplier).astype(np.int64)
    remainder = per_kernel - int(counts.sum())
    i = 0
    while remainder > 0:
        counts[i] += 1
        remainder -= 1
        i = (i + 1) % len(counts)
    return dilations, counts


def quantiles(n: int) -> np.ndarray:
    """The reference's low-discrepancy quantiles: ``(i * golden ratio) mod 1``, i = 1 .. n."""
    return (np.arange(1, n + 1) * ((np.sqrt(5.0) + 1.0) / 2.0)) % 1.0


def _response(z: np.ndarray, dilation: int, kernel: int) -> np.ndarray:
    """Kernel ``kernel``'s zero-padded 'same' response to series ``z [N, L]`` at ``dilation``."""
    n, length = z.shape
    half = KERNEL_LENGTH // 2
    pad = half * dilation
    padded = np.zeros((n, length + 2 * pad))
    padded[:, pad : pad + length] = z
    # tap j reads z[t + (j - 4) * dilation]
    taps = [padded[:, j * dilation : j * dilation + length] for j in range(KERNEL_LENGTH)]
    total = taps[0].copy()
    for tap in taps[1:]:
        total += tap
    a, b, c = KERNEL_INDICES[kernel]
    return 3.0 * (taps[a] + taps[b] + taps[c]) - total


class MiniRocket(TransformerMixin, BaseEstimator):
    """Multivariate MiniRocket: ``[N, n_timepoints * C]`` (time-major) -> PPV features.

    Columns of the input are ``n_timepoints`` frames of ``C`` channels, oldest frame first
    (what :class:`~gripnet.models.features.PressureFeatures` gives with ``frames="all"``);
    ``n_timepoints`` is set by the model factory from ``window.k``. ``n_features`` is rounded
    down to a multiple of 84 (the reference does the same). Fitted attributes:
    ``dilations_``, ``features_per_dilation_``, ``channels_`` (one index array per
    combination), ``biases_`` and ``n_features_out_``.
    """

    def __init__(
        self,
        n_timepoints: int = 9,
        n_features: int = 10_000,
        max_dilations_per_kernel: int = 32,
        random_state: int | None = None,
    ) -> None:
        self.n_timepoints = n_timepoints
        self.n_features = n_features
        self.max_dilations_per_kernel = max_dilations_per_kernel
        self.random_state = random_state

    def _series(self, X: Any, reset: bool) -> np.ndarray:
        X = validate_data(self, X, reset=reset)
        length = int(self.n_timepoints)
        if X.shape[1] % length:
            raise ValueError(
                f"MiniRocket: {X.shape[1]} columns are not n_timepoints={length} frames of "
                "equal channels"
            )
        z = np.asarray(X, dtype=np.float64).reshape(X.shape[0], length, -1)
        return np.ascontiguousarray(z.transpose(0, 2, 1))  # [N, C, L]

    def fit(self, X: Any, y: Any = None) -> MiniRocket:
        length = int(self.n_timepoints)
        if length < KERNEL_LENGTH:
            raise ValueError(
                f"MiniRocket needs series of at least {KERNEL_LENGTH} points; the window has "
                f"{length} frames (set window.k >= {KERNEL_LENGTH})"
            )
        if int(self.n_features) < N_KERNELS:
            raise ValueError(f"MiniRocket: n_features must be >= {N_KERNELS}")
        if int(self.max_dilations_per_kernel) < 1:
            raise ValueError("MiniRocket: max_dilations_per_kernel must be >= 1")
        series = self._series(X, reset=True)
        n, n_channels, _ = series.shape
        if n == 0:
            raise ValueError("MiniRocket: no training window")
        rng = check_random_state(self.random_state)
        dilations, per_dilation = fit_dilations(
            length, int(self.n_features), int(self.max_dilations_per_kernel)
        )
        n_combinations = N_KERNELS * len(dilations)
        max_exponent = np.log2(min(n_channels, KERNEL_LENGTH) + 1)
        n_ch = (2 ** rng.uniform(0, max_exponent, n_combinations)).astype(np.int64)
        n_ch = np.clip(n_ch, 1, n_channels)
        channels = [rng.choice(n_channels, int(c), replace=False) for c in n_ch]
        per_kernel = int(per_dilation.sum())
        q = quantiles(N_KERNELS * per_kernel)
        biases = []
        start = 0
        combo = 0
        for d, n_feat in zip(dilations, per_dilation, strict=True):
            for kernel in range(N_KERNELS):
                example = series[rng.randint(n)][channels[combo]].sum(axis=0)[None]
                response = _response(example, int(d), kernel)[0]
                biases.append(np.quantile(response, q[start : start + n_feat]))
                start += n_feat
                combo += 1
        self.dilations_ = dilations
        self.features_per_dilation_ = per_dilation
        self.channels_ = channels
        self.biases_ = biases
        self.n_features_out_ = int(sum(b.size for b in biases))
        return self

    def transform(self, X: Any) -> np.ndarray:
        """``[N, n_features_out_]`` float32 PPV features (fractions of the series length)."""
        check_is_fitted(self)
        series = self._series(X, reset=False)
        out = np.empty((series.shape[0], self.n_features_out_), dtype=np.float32)
        for s in range(0, series.shape[0], _CHUNK):
            out[s : s + _CHUNK] = self._transform(series[s : s + _CHUNK])
        return out

    def _transform(self, series: np.ndarray) -> np.ndarray:
        n = series.shape[0]
        cols = []
        combo = 0
        for d_index, d in enumerate(self.dilations_):
            pad = (KERNEL_LENGTH // 2) * int(d)
            for kernel in range(N_KERNELS):
                z = series[:, self.channels_[combo]].sum(axis=1)
                response = _response(z, int(d), kernel)
                if (d_index + kernel) % 2:
                    response = response[:, pad : response.shape[1] - pad]
                bias = self.biases_[combo]
                cols.append((response[:, :, None] > bias[None, None, :]).mean(axis=1))
                combo += 1
        return np.concatenate(cols, axis=1) if cols else np.zeros((n, 0))

    def get_feature_names_out(self, input_features: Any = None) -> np.ndarray:
        check_is_fitted(self)
        return np.asarray([f"minirocket{i}" for i in range(self.n_features_out_)], dtype=object)
