"""The heads; importing this package registers all of them."""

from causalnav.models.cells import cnn, lstm

__all__ = ["cnn", "lstm"]
