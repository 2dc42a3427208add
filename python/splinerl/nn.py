"""torch.nn modules built on the spline ops."""
import torch

from ._spline import _OPTION_NAMES, spline_cvar, spline_mean, spline_quantiles


class SplineQuantileHead(torch.nn.Module):
    """SPL-DQN's head (paper Section 3.2, Figure 1) for your own network: features [..., F]
    -> one monotonic spline quantile function per action.

    One linear layer maps the features to num_actions x (3K + 1) numbers, viewed as the
    packed spline parameters [..., num_actions, 3K+1] (the Knots Logit Network's K width,
    K height and K-1 derivative logits, then the Bin Scale Network's alpha and beta; both
    networks are linear maps of the same features, so they are one layer here, as in
    splinerl's C++ head). Quantiles can cross nowhere: every function is increasing in tau.

        head = SplineQuantileHead(64, num_actions=2, num_bins=8)
        q = head(features, tau)      # [B, 2, N] quantiles at tau [N] (or [B, 2, N])
        v = head.mean(features)      # [B, 2] exact means, for acting

    spline_options: the keyword options of splinerl.spline_quantiles (min_bin_width, ...).
    """

    def __init__(self, in_features, num_actions, num_bins, *, bias=True, **spline_options):
        super().__init__()
        for name, value in (("in_features", in_features), ("num_actions", num_actions),
                            ("num_bins", num_bins)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"SplineQuantileHead: {name} must be an integer >= 1, got {value!r}")
        unknown = sorted(set(spline_options) - set(_OPTION_NAMES))
        if unknown:
            raise TypeError(f"SplineQuantileHead: unknown spline option(s) {', '.join(unknown)} "
                            f"(known: {', '.join(_OPTION_NAMES)})")
        self.in_features = in_features
        self.num_actions = num_actions
        self.num_bins = num_bins
        self.spline_options = dict(spline_options)
        self.linear = torch.nn.Linear(in_features, num_actions * (3 * num_bins + 1), bias=bias)

    def params(self, features):
        """The packed spline parameters [..., num_actions, 3K+1]."""
        if features.shape[-1:] != (self.in_features,):
            raise ValueError(f"SplineQuantileHead: features must have shape [..., {self.in_features}], "
                             f"got {list(features.shape)}")
        out = self.linear(features)
        return out.view(*features.shape[:-1], self.num_actions, 3 * self.num_bins + 1)

    def forward(self, features, tau):
        """Quantiles [..., num_actions, N] at fractions tau ([N], or broadcastable to
        [..., num_actions, N])."""
        return spline_quantiles(self.params(features), tau, **self.spline_options)

    def mean(self, features):
        """The exact mean of each action's distribution [..., num_actions]."""
        return spline_mean(self.params(features), **self.spline_options)

    def cvar(self, features, alpha):
        """Lower-tail CVaR at level alpha of each action's distribution [..., num_actions]."""
        return spline_cvar(self.params(features), alpha, **self.spline_options)

    def extra_repr(self):
        return (f"in_features={self.in_features}, num_actions={self.num_actions}, "
                f"num_bins={self.num_bins}")
