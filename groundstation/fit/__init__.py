"""Fit B2's model to flights: the paper's future work (section V), from on-board logs.

The flight computer logs every control tick of a flight (``protocols.flightlog``); the ground
downloads the log (``b2gs logs download``) and estimates the model's aerodynamic scale
factors from it (``b2gs fit-model``), each flight's launch its own unknown:

* :mod:`.data`: a log as the fit reads it (the release, the window, refusals by name);
* :mod:`.model`: the planner's model driven by the logged commands, compiled;
* :mod:`.problem`: unknowns, residuals weighted by the VN-100's noise, shooting defects;
* :mod:`.estimator`: generalized Gauss-Newton, standard errors, identifiability;
* :mod:`.report`: the parameter file for the planner, the summary, the figure.

docs/model.md ("Fitting the model to flights") gives the method and what each maneuver
identifies.
"""
