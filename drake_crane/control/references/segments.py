"""The straight rest-to-rest quintic segment, shared by the rectangle and the waypoints (tool
points or joint vectors).

The position along the segment follows ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5``
on ``tau in [0, 1]``: zero velocity and acceleration at both ends (the
point-to-point profile of the paper's Sec. VII), a peak speed ``15/8 L/T``.
"""


def quintic(tau):
    """``s, s', s'', s'''`` of the rest-to-rest quintic ``10 t^3 - 15 t^4 + 6 t^5``."""
    t2 = tau * tau
    return (
        t2 * tau * (10 - 15 * tau + 6 * t2),
        30 * t2 * (1 - 2 * tau + t2),
        60 * tau * (1 - 3 * tau + 2 * t2),
        60 * (1 - 6 * tau + 6 * t2),
    )


def quintic_segment(a, b, duration, tau):
    """``[p, dp, ddp, dddp]`` (tuples of ``a``'s length: a tool point ``(x, z)`` or a joint
    vector) at ``tau`` (``t / duration`` along it) of the straight quintic from point ``a`` to
    point ``b`` in ``duration`` seconds."""
    s0, s1, s2, s3 = quintic(tau)
    d = [bk - ak for ak, bk in zip(a, b)]
    t1, t2, t3 = duration, duration**2, duration**3
    return [
        tuple(ak + s0 * dk for ak, dk in zip(a, d)),
        tuple(s1 / t1 * dk for dk in d),
        tuple(s2 / t2 * dk for dk in d),
        tuple(s3 / t3 * dk for dk in d),
    ]
