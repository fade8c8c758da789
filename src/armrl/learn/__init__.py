"""Learners as ``init`` / ``act`` / ``update`` over explicit state pytrees, keys passed in."""
