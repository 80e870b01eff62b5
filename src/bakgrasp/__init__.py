"""bakgrasp."""
