"""Hydra plugin of loki-exp: the resumable sweeper (``hydra/sweeper=resumable``)."""
