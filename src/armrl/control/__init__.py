"""Conventional controllers as ``init`` / ``update`` pairs over explicit state."""
