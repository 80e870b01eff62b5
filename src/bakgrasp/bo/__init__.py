"""Bayesian optimisation with the Bernoulli Alternation Kernel (BoTorch/GPyTorch), batched over runs and methods."""
