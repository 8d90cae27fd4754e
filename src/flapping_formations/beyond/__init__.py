"""Layer 5, beyond the paper: the drag law, unequal flyers, passive chains, rings, robustness and the
cost/margin trade-off."""
