"""Physics effects: small objects with optional hooks that the time loop calls.

The loop calls only the effects a simulation was given, and only the hooks an effect defines
(a hook left as the base-class method is never called: ``Effect.implements`` decides), so a run
without gravity never builds a gravity tree and a box without stars never computes a UV field.

Hooks (all optional):

- ``setup(sim)``: once, before the first step (register fields, check units and parameters).
- ``accelerations(sim) -> (N, D) array``: added to the hydrodynamic accelerations.
- ``sources(sim, dt)``: change particle state over a step at fixed positions (operator split),
  e.g. radiative cooling of the entropy; called after the drift, once the new densities are
  known and before the forces are computed. It acts on the gas particles ``sim.active_gas``
  (all gas for global steps; with block steps those whose step ends now), and ``dt`` is
  their step: a scalar, or one value per active gas particle.
- ``events(sim)``: after each step (star formation, feedback, particle creation).
- ``reindex(sim, src)``: the particle set changed (``Simulation.convert_gas``): particle k
  is now the former particle ``src[k]``; reorder per-particle state kept outside
  ``sim.particles.fields`` (which the simulation reorders itself).
- ``timestep(sim, idx=None) -> float or array``: the largest step this effect allows, for
  all particles or per particle (block steps use the per-particle limits): one value per
  particle of ``idx`` (an index array), or per particle of all N for idx None. Block
  substeps ask only for the particles whose steps end, so a hook costs O(|idx|) there.
- ``sim.active`` (indices or a slice) are the particles that get new forces in this step:
  ``accelerations`` need only be right for them.
- ``diagnostics(sim) -> dict``: numbers for the progress line and the log.
- ``energy(sim) -> float``: energy this effect stores (e.g. potential energy), for the
  conservation monitor; ``energy_change(sim) -> float`` energy it has injected or removed so
  far (cooling, feedback), so the monitor can check the balance.
"""
from __future__ import annotations


class Effect:
    """Base class of physics effects; subclasses override the hooks they need."""

    #: name in the registry (scenes refer to effects by this name)
    name = "effect"
    #: parameters as hydro.schema.Key objects (type, default, range, doc): the one schema
    #: that checks scenes, fills defaults and prints ``hydro run --help``
    schema: dict = {}
    #: parameter defaults, derived from ``schema``
    defaults: dict = {}

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        if "schema" in cls.__dict__:
            cls.defaults = {k: key.default for k, key in cls.schema.items()}

    @classmethod
    def check_scene(cls, params: dict, resolved: dict, where) -> None:
        """Checks of this effect's parameters against the rest of the scene, before anything
        is built; ``where(key)`` names a key for the message. Raise hydro.schema.InputError."""

    def __init__(self, **params):
        unknown = sorted(set(params) - set(self.defaults))
        if unknown:
            raise ValueError(f"unknown parameter(s) {unknown} for effect {self.name!r}; "
                             f"valid parameters: {sorted(self.defaults)}")
        self.params = {**self.defaults, **params}

    HOOKS = ("setup", "accelerations", "sources", "events", "timestep", "diagnostics",
             "energy", "energy_change", "reindex")

    def implements(self, hook: str) -> bool:
        """True if this effect overrides ``hook`` (the loop skips hooks it does not)."""
        return getattr(type(self), hook) is not getattr(Effect, hook)

    def describe(self) -> dict:
        return {"name": self.name, **self.params}

    # --- hooks (never called unless overridden) -------------------------------------------
    def setup(self, sim):
        pass

    def accelerations(self, sim):
        return None

    def sources(self, sim, dt):
        pass

    def events(self, sim):
        pass

    def reindex(self, sim, src):
        pass

    def timestep(self, sim, idx=None):
        return float("inf")

    def diagnostics(self, sim):
        return {}

    def energy(self, sim):
        return 0.0

    def energy_change(self, sim):
        return 0.0
