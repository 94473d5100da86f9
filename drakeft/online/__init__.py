"""Drake-free online estimators and controllers (numerics layer; the LeafSystems in
drakeft.systems wrap them)."""
