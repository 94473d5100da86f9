"""drakeft.payload: payload identification and the natural adaptive law's systems.

- drakeft.payload.systems: ``NaturalAdaptiveController``, the natural adaptive
  law (drakeft.online.natural) as a continuous-time LeafSystem controller.
- drakeft.payload.estimator: the payload's 10 parameters from the end link's
  regressor columns with the known arm moved to the measured side (FT law with
  forgetting, optionally projected on the pseudo-inertia cone);
  drakeft.payload.parameters (the vendors' form, the physical-set check) and
  drakeft.payload.cone (the projections on the pseudo-inertia cone).
- drakeft.payload.simulate: a closed-loop run with pick-up, swap and release
  (a welded body's spatial inertia changed in the context), sensors and
  friction, and its metrics.
- drakeft.payload.config: ``experiment: payload``'s YAML schema and validate.
- drakeft.payload.experiment: one run, its metrics.json and logs.npz
  (``drakeft run cfg.yaml --out D``); docs/payload.md.
"""
