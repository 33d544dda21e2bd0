"""celtex.nodes — the stages."""
