"""The live estimator without ROS: the monitor (``monitor``: estimator, rates, levels,
events), the session (``session``: input queue and decoding, publishing and recording,
counters, latency) and the Foxglove live view (``foxglove``, ``foxglove_server``).

Nothing is imported here: the Foxglove server's own process imports this package and
needs none of the estimator.
"""
