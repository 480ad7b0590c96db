"""Physics effects selected by name (see hydro.effects.base for the hooks)."""
from .base import Effect

__all__ = ["Effect"]
