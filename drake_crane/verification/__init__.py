"""The numerical stability proof: virtual power flows at every cutting point and the
checks of eqs. 3, 27 and 31 on a recorded run.
"""
