"""Many runs: the paper's reproduction, robustness scenarios, parameter sweeps, and the
one process pool they share.
"""
