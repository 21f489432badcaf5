"""The cells, one per registered model; importing this package registers all of them."""

from causalnav.models.cells import cfc, cnn, ctgru, lstm, ncp, ode_rnn

__all__ = ["cfc", "cnn", "ctgru", "lstm", "ncp", "ode_rnn"]
