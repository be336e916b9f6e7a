"""One flywheel sample through the model and both metrics in one compiled call.

The live node steps one sample per input message. On ``Estimator.push``'s general path a
sample is three compiled calls (the model's ``advance``, the since-start metrics'
``_accumulate``, the window's ``_slide``) with Python between them: the gate's segments,
the stepper's chunks, each wrapper's arrays; that glue cost more than the model itself
(docs/performance.md, "One sample, one call"). ``step_one`` makes the same three calls, in
the same order, on the same arrays, from compiled code: the same bits (tested against the
general path, tests/test_one_sample.py).

``Estimator.push_ns`` takes it only where the general path would make exactly these calls:
one sample, the model running, the gate passing the sample as it came, and numba's
dispatchers in use (the node's warm-up realises them; ``estimate`` runs the ahead-of-time
kernels, which this one is not among). A state that left its bounds returns before the
metrics (the stepper's reset follows in Python, as on the general path), and a full
window ring stops ``_slide`` early (``WindowedMetrics.finish`` grows it and goes on).
``observe.ensemble.observe_one`` is the same for the observer (``Observer.push``).
"""

from __future__ import annotations

from ._jit import njit
from .integrate.kernel import advance
from .signals.metrics import _accumulate
from .signals.window import _slide


@njit(cache=True, error_model="numpy")
def step_one(model, method, x, mode, p, limits, t_a, w_a, theta0, ts, ws, h_max, n_out,
             max_events, out, mean, sub, counts, cache, b, acc, run, width, b_win, ring,
             times, dmax, dmin, state, win):
    """``advance`` (``Stepper.advance_args``), then, where the state stayed in bounds,
    ``_accumulate`` (``RunningMetrics.accumulate_args``, into ``run``) and ``_slide``
    (``WindowedMetrics.slide_args``, into ``win``) of its rows. Returns advance's (k_bad,
    theta0) and the first row the window did not take (0 after a divergence)."""
    k_bad, theta0 = advance(model, method, x, mode, p, limits, t_a, w_a, theta0, ts, ws,
                            h_max, n_out, max_events, out, mean, sub, counts, cache)
    if k_bad >= 0:
        return k_bad, theta0, 0
    _accumulate(sub, b, acc, run)
    return k_bad, theta0, _slide(ts, sub, width, b_win, ring, times, dmax, dmin, state, win, 0)

