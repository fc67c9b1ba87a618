"""Gradient-based tuning and identification built on jaxtrack's public API."""
