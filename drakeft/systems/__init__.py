"""Drake LeafSystems of drakeft: sources, sensors, filters, estimators, controllers.

Each module holds the blocks of one part of the paper; import them from there
(e.g. ``from drakeft.systems.kinematic import KinematicFilter``).
"""
