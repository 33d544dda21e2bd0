"""celtex.graph — the engine."""
