"""celtex.graph — the engine: node model, USD shot loading, hashing, cache, evaluation, CLI.

Importing it registers nothing with USD: celtex's codeless schema and its layers' search
paths are set up when a shot is first loaded or created (see :mod:`celtex.graph.schema`).
"""
