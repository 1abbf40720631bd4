"""Deployment: prescribed length profiles and the optimal deployment designed with IPOPT.

Modules, one idea each: ``profile`` (the knot profile L(t), the exchange format),
``problem`` (the problem statement from a scenario's [deployment] table), ``dynamics``
(the propagation model with the length, its rate and acceleration as node values),
``transcription`` (direct collocation of the problem into an NLP), ``guess`` (the
built-in starts), ``solve`` (IPOPT, the starts, the result), ``verification``
(re-simulation of a profile with the full model), ``baselines`` (constant deceleration,
Rupp's tension law) and ``plots``. Nothing is imported here, so the scenario layer can read
profiles without loading the optimiser.
"""
