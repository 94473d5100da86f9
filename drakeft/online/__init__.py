"""Drake-free online estimators (numerics layer: no pydrake imports).

Each estimator follows the protocol of the handbook: ``initial_state()``,
``step(state, h, S, y)`` in place, ``estimate(state)``, ``excitation(state)``,
``rejected(state)`` and ``update(h, S, y)`` on an internal state. The LeafSystem
wrapper is drakeft.systems.estimators.EstimatorSystem.
"""
