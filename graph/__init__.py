"""celtex.graph — the engine: node model, USD shot loading, hashing, cache, evaluation, CLI.

Importing this package registers celtex's USD codeless schema, which must happen before
anything touches USD's schema registry (DESIGN.md, "The shot in USD").
"""

from .schema import register_schema_plugin

register_schema_plugin()
