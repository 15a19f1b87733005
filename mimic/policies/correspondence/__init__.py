"""Vive → Baxter correspondence models (thesis ch. 2): linear, kernel ridge, SVR and the deep MLP.

``fit_model`` (in :mod:`.train`) trains one, ``load_model`` (in :mod:`.model`) loads any checkpoint;
all share ``predict(state (n, 14)) -> joints (n, 7)``.
"""
