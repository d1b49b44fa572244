"""Exporters: each reads result dataclasses (``pcrecon.model`` and friends) and
writes one format.  They never recompute geometry.  All writes are atomic."""
