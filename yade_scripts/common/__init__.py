"""The one YADE layer shared by every scenario.

- ``engines``: scene from meshes, the engine-list factory (contact law, kinematic
  engines, optional time stepper), engines and functors by label, the outflow;
- ``runner``: the run context (parameters, declared fields, tick hooks), the recorder,
  the blow-up guard and the phase loop;
- ``samplers``: the standard recorded quantities (kinetic energy, largest overlap,
  discharged mass, grains and mass in the silo, force on a group of facets);
- ``stopping``: when a phase ends (emptied, blocked for a window, at rest).

Only this package and the scenario scripts import YADE; they run under
``yade_scripts/yade_noserver -n -x`` (no network listeners) and ``yade-batch``.
"""
